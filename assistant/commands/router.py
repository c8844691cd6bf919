"""`krr-assistant router --listen ENDPOINT`: a zenoh router, one bus for several machines.

The simulator, the runtime and any monitors then join it with ``--connect ENDPOINT`` (as
peers) or ``--connect ENDPOINT --client`` (as clients, which route only through the router).
It is zenoh's own router, configured, not re-implemented: ``--zenoh-config FILE`` starts from
a JSON5 profile (users, passwords, access control: ``config/zenoh/``), ``--listen`` replaces its
listen endpoints. It runs until Ctrl-C or SIGTERM; a taken endpoint or a rejected profile is
one line and exit 2.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
from typing import Any

from assistant.commands import stop_on_signals
from assistant.settings import add_common_options
from bus.config import ZenohConfig
from bus.zenoh_transport import ZenohTransport


def add_parser(sub: Any) -> None:
    """Register `router` on the top-level sub-parsers."""
    p = sub.add_parser(
        "router", help="a zenoh router: one bus for processes on several machines",
        description="Run a zenoh session in router mode. Other processes join with --connect "
        "ENDPOINT (and --client to route only through it).")
    p.add_argument("--listen", metavar="ENDPOINT", action="append", default=[],
                   help="endpoint to listen on, e.g. tcp/0.0.0.0:7447 (repeatable)")
    p.add_argument("--zenoh-config", metavar="FILE",
                   help="zenoh JSON5 router profile (users, access control)")
    add_common_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Route until Ctrl-C or SIGTERM."""
    config = ZenohConfig.router(args.listen, args.zenoh_config)
    asyncio.run(_main(config, bool(args.json)))
    return 0


async def _main(config: ZenohConfig, as_json: bool) -> None:
    stop = stop_on_signals()
    async with await ZenohTransport.open(config):
        if as_json:
            print(json.dumps({"event": "ready", "bus": config.describe()}), flush=True)
        print(f"router: {config.describe()}; Ctrl-C to stop", file=sys.stderr, flush=True)
        await stop.wait()

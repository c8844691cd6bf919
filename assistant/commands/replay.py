"""`krr-assistant replay FILE.mcap`: put a recording's bus samples back on the bus, in time order.

The samples are the raw ones a recorder wrote (`monitor --record`), sent byte for byte on their
own keys, paced by their recorded log times divided by ``--speed`` (0: as fast as possible), so
the text monitor, the Foxglove view or any zenoh client sees the run again. ``--from T`` starts
T seconds into the recording, ``--key EXPR`` replays only matching keys. Before the first
sample it waits (``--wait``, default 5 s) until some subscriber matches the first key, since a
sample put before a subscriber is known reaches nobody.

A file without its summary (its recorder was killed) holds everything up to its last complete
chunk: replay says how much and stops with exit 2, unless ``--recover`` is given, which replays
what was recovered. A file that is not MCAP, or holds no bus samples, is an error (exit 2).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from assistant.commands import stop_on_signals
from assistant.settings import CommonSettings, add_bus_options, add_common_options
from assistant.watch.recording import Recording, Sample, read_recording
from bus.config import ZenohConfig
from bus.errors import BadInputError
from bus.keyexpr import check_expr
from bus.protocols import Transport
from bus.zenoh_transport import ZenohTransport


def add_parser(sub: Any) -> None:
    """Register `replay` on the top-level sub-parsers."""
    p = sub.add_parser(
        "replay", help="put a recorded run (MCAP) back on the bus, in time order",
        description="Publish the bus samples of an MCAP recording (monitor --record) on their "
        "keys, byte for byte, paced as recorded. Joins the local bus unless told otherwise.")
    p.add_argument("file", metavar="FILE.mcap", help="the recording")
    p.add_argument("--speed", type=float, default=1.0, metavar="X",
                   help="playback speed (default 1; 0: as fast as possible)")
    p.add_argument("--from", dest="start", type=float, default=0.0, metavar="T",
                   help="start T seconds into the recording (default 0)")
    p.add_argument("--key", metavar="EXPR", help="replay only keys matching EXPR")
    p.add_argument("--recover", action="store_true",
                   help="replay what a truncated recording holds instead of stopping")
    p.add_argument("--wait", type=float, default=5.0, metavar="S",
                   help="wait at most S seconds for a subscriber before the first sample")
    add_bus_options(p)
    add_common_options(p)
    p.set_defaults(func=run)


@dataclass(frozen=True, slots=True)
class ReplaySettings:
    """What `replay` is told, validated once from the command line."""

    common: CommonSettings
    """The options every command takes (only ``--json`` matters here)."""
    file: Path
    """The recording."""
    speed: float
    """Playback speed, not negative (0: as fast as possible)."""
    start: float
    """Seconds into the recording to start at, not negative."""
    key: str | None
    """Only keys matching this expression (None: all)."""
    recover: bool
    """Replay a truncated recording's recovered samples instead of stopping."""
    wait: float
    """Seconds to wait for a subscriber before the first sample, not negative."""
    zenoh_config: str | None
    """A zenoh JSON5 config file."""
    connect: tuple[str, ...]
    """Zenoh endpoints to connect to."""
    client: bool = False
    """Join as a zenoh client of the `connect` endpoints (``--client``)."""

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> ReplaySettings:
        """The settings of the parsed command line of `replay`.

        Raises:
            BadInputError: A value out of range (one line naming the option).
        """
        for name, value in (("--speed", args.speed), ("--from", args.start),
                            ("--wait", args.wait)):
            if not (math.isfinite(value) and value >= 0):
                raise BadInputError(f"{name} must be a non-negative number, not {value}")
        return cls(common=CommonSettings.from_args(args), file=Path(args.file),
                   speed=float(args.speed), start=float(args.start),
                   key=None if args.key is None else check_expr(args.key),
                   recover=bool(args.recover), wait=float(args.wait),
                   zenoh_config=args.zenoh_config, connect=tuple(args.connect),
                   client=bool(args.client))


def run(args: argparse.Namespace) -> int:
    """Replay the recording; 0 once every sample was sent."""
    settings = ReplaySettings.from_args(args)
    rec = read_recording(settings.file, settings.key)
    if not rec.complete and not settings.recover:
        raise BadInputError(f"{rec.describe()}; replay them with --recover")
    samples = window(rec, settings.start)
    config = ZenohConfig.from_options(settings.zenoh_config, settings.connect,
                                      client=settings.client)
    print(f"replay: {rec.describe()}; sending {len(samples)} from {settings.start:g} s at "
          f"x{settings.speed:g}", file=sys.stderr, flush=True)
    sent = asyncio.run(_main(config, samples, settings))
    if settings.common.json:
        print(json.dumps({"event": "replayed", "sent": sent, "samples": len(samples),
                          "complete": rec.complete}))
    else:
        print(f"replay: sent {sent} of {len(samples)} samples", file=sys.stderr)
    return 0


def window(rec: Recording, start: float) -> list[Sample]:
    """The samples from ``start`` seconds after the recording's first one on."""
    if not rec.samples:
        return []
    t0 = rec.samples[0].log_time + int(start * 1e9)
    return [s for s in rec.samples if s.log_time >= t0]


async def _main(config: ZenohConfig, samples: list[Sample], settings: ReplaySettings) -> int:
    stop = stop_on_signals()
    async with await ZenohTransport.open(config) as bus:
        if samples and settings.wait > 0:
            await bus.wait_for_subscribers(samples[0].key, settings.wait)
        return await replay(bus, samples, settings.speed, stop)


async def replay(bus: Transport, samples: list[Sample], speed: float,
                 stop: asyncio.Event) -> int:
    """Publish ``samples`` as recorded, paced by their log times / ``speed``; how many went."""
    loop = asyncio.get_running_loop()
    sent = 0
    if not samples:
        return 0
    wall0, log0 = loop.time(), samples[0].log_time
    for s in samples:
        if stop.is_set():
            break
        if speed > 0:
            due = wall0 + (s.log_time - log0) / 1e9 / speed
            delay = due - loop.time()
            if delay > 0:
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(stop.wait(), delay)
                if stop.is_set():
                    break
        await bus.publish_raw(s.key, s.payload)
        sent += 1
    return sent

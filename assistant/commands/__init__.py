"""One module per `krr-assistant` sub-command, each with `add_parser` and `run`.

`stop_on_signals` is the one helper the long-running ones (sim, monitor, replay, router) share.
"""

from __future__ import annotations

import asyncio
import contextlib
import signal


def stop_on_signals() -> asyncio.Event:
    """An event set by Ctrl-C (SIGINT) or SIGTERM, for a command serving until told to stop.

    Call it inside the running loop. Where the loop cannot take signal handlers (not the
    main thread, or a platform without them), the event is only set by its owner.
    """
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(NotImplementedError, RuntimeError):
            loop.add_signal_handler(sig, stop.set)
    return stop

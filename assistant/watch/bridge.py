"""The bridge loop: bus samples, as sent, into a view (the live server, a recording or both).

Read-only by construction: it takes a `bus.protocols.BusReader`, which has no way to publish.
It subscribes once, undecoded (`subscribe_raw`, batched every `BATCH_S`), so every sample
reaches the view exactly as it was sent, with the time the bridge took it as its log time; the
decoded message then feeds the typed view channels (a payload that does not decode is still
recorded raw, and only that): stream keys are thinned to `VIEW_RATE` per key, keys without a
view are never decoded. The queue is large (a recording must not lose samples to a burst);
`BridgeStats.dropped` says if it ever did. Timers re-log the map (for viewers that join late)
and close the recording's chunk in progress (so a recorder killed outright loses at most one
period).
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

from bus import codec
from bus.errors import PayloadError
from bus.messages import Message
from bus.protocols import BusReader

QUEUE = 100_000
"""Samples the bridge's subscription holds before dropping the oldest."""

BATCH_S = 0.02
"""The subscription hands samples over in batches this many seconds apart (`bus.protocols`'s
``batch_s``): one wake-up a period instead of one a burst, about half the bridge's CPU at
simulator rates. Log times are those of the batch's hand-over, so they step by up to this
much (a viewer drawing at 30 Hz, or a replay, sees no difference)."""

VIEWED = frozenset({"pose", "sim/truth", "sim/scan", "sim/walkers", "nav/goal", "nav/result",
                    "belief", "dialog", "task", "knowledge", "request", "request/error"})
"""Key suffixes with a typed view; samples on other keys (odometry, clock, cmd_vel, moves) are
recorded raw and never decoded."""

STREAMS = frozenset({"pose", "sim/truth", "sim/scan", "sim/walkers"})
"""Sensor-rate suffixes whose typed view is thinned to `VIEW_RATE` per key (a simulator run
faster than real time sends hundreds a second; a viewer draws a few tens). Events never are,
and the raw recording never is."""

VIEW_RATE = 30.0
"""Typed views of a stream key per wall-clock second, at most."""


class ViewSink(Protocol):
    """Where the bridge puts samples (`assistant.watch.foxglove_view.FoxgloveView`)."""

    def raw(self, key: str, payload: bytes, log_time: int) -> None:
        """Log one sample as sent; ``log_time`` in nanoseconds."""
        ...

    def message(self, msg: Message, log_time: int) -> None:
        """Log the typed view of one decoded message."""
        ...

    def show_map(self, log_time: int) -> None:
        """Log the map scene."""
        ...

    def flush(self) -> None:
        """Close the recording's chunk in progress (no-op without a recording)."""
        ...


@dataclass
class BridgeStats:
    """What the bridge saw."""

    samples: int = 0
    """Samples logged."""
    bad: int = 0
    """Of those, payloads that did not decode (logged raw only)."""
    dropped: int = 0
    """Samples lost to the bounded queue (0 unless the view fell behind)."""
    counts: dict[str, int] = field(default_factory=dict)
    """Samples per key."""


async def bridge(bus: BusReader, expr: str, view: ViewSink, stop: asyncio.Event, *,
                 clock_ns: Callable[[], int], map_period: float = 2.0,
                 flush_period: float = 1.0, ready: Callable[[], None] | None = None
                 ) -> BridgeStats:
    """Feed ``view`` from ``expr`` until ``stop`` is set; then drain what is queued."""
    stats = BridgeStats()
    counts = stats.counts
    gap = int(1e9 / VIEW_RATE)
    last_view: dict[str, int] = {}
    kinds: dict[str, int] = {}
    """Per key: 0 not viewed, 1 viewed, 2 viewed and thinned (a stream); a key's kind is
    fixed, so its suffix is looked up once."""
    sub = bus.subscribe_raw(expr, maxsize=QUEUE, batch_s=BATCH_S)
    view.show_map(clock_ns())
    if ready is not None:
        ready()

    def take(key: str, payload: bytes) -> None:
        t = clock_ns()
        view.raw(key, payload, t)
        stats.samples += 1
        counts[key] = counts.get(key, 0) + 1
        kind = kinds.get(key)
        if kind is None:
            suffix = key.split("/", 2)[-1]
            kind = kinds[key] = 0 if suffix not in VIEWED else 2 if suffix in STREAMS else 1
        if not kind:
            return
        if kind == 2:
            last = last_view.get(key)
            if last is not None and t - last < gap:
                return
            last_view[key] = t
        try:
            msg: Message = codec.decode(payload)
        except PayloadError:
            stats.bad += 1
            return
        view.message(msg, t)

    async def pump() -> None:
        # One wake-up per burst: what arrived with the awaited sample is taken at once.
        while True:
            try:
                key, payload = await sub.recv()
            except EOFError:
                return
            take(key, payload)
            for key, payload in sub.take_ready():
                take(key, payload)

    async def every(period: float, fn: Callable[[], None]) -> None:
        while True:
            await asyncio.sleep(period)
            fn()

    async with asyncio.TaskGroup() as tg:
        tasks = [
            tg.create_task(pump(), name="bridge-pump"),
            tg.create_task(every(map_period, lambda: view.show_map(clock_ns())),
                           name="bridge-map"),
            tg.create_task(every(flush_period, view.flush), name="bridge-flush"),
        ]
        await stop.wait()
        for task in tasks:
            task.cancel()
    for key, payload in sub.take_ready():
        take(key, payload)
    stats.dropped = sub.dropped
    with contextlib.suppress(Exception):
        await sub.close()
    return stats

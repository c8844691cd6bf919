"""`--record-ros2 DIR`: the ROS 2 topics on the bus into a rosbag2, as ``ros2 bag record`` would.

The recorder subscribes to every rmw_zenoh data key of one ROS domain (``<domain>/**``, raw
samples, asking transient-local publishers for what they keep so a ``/map`` latched before it
started is recorded too) and, with the bridge key style, to the bare keys of `BRIDGE_TOPICS`.
Each key names its topic (the chunks between the domain and the type) and its type (the DDS
type chunk); the payload is written to the bag exactly as it crossed the wire (CDR, never
re-encoded) with `bus.ros2.cdr.BagWriter`, stamped with the time it was received.

A topic's offered QoS is taken from its publisher's liveliness token (read before the topic's
first message is written), else from `LATCHED_TOPICS`, so ``ros2 bag play`` latches ``/map``
and ``/tf_static`` again. Services are queries, not samples, and are never recorded. A sample
whose type the type store does not know, that has no message definition (an action's own
message types) or that is not plain CDR is skipped, counted per reason and type, and
said once. The bag is closed (its metadata.yaml written) whichever way recording stops.
"""

from __future__ import annotations

import asyncio
import contextlib
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from bus.protocols import ItemSubscription, LivelinessWatch, WireBus, WireSample
from bus.ros2.cdr import CDR_HEADER, BagWriter, CdrError, Interfaces, interfaces
from bus.ros2.convert import CLOCK, LASER_SCAN, OCCUPANCY_GRID, ODOMETRY, TF, TWIST
from bus.ros2.wire import (
    LATCHED_QOS,
    LIVELINESS_ROOT,
    EntityKind,
    KeyStyle,
    Qos,
    parse_data_key,
    parse_entity_token,
)

QUEUE = 100_000
"""Samples the recorder's subscription holds before dropping the oldest."""

LATCHED_TOPICS = {"/map": LATCHED_QOS, "/tf_static": LATCHED_QOS}
"""Topics recorded as transient local when no publisher's token says otherwise (ROS 2's
map servers and static transform broadcasters latch them)."""

BRIDGE_TOPICS = {"/scan": LASER_SCAN, "/odom": ODOMETRY, "/tf": TF, "/tf_static": TF,
                 "/map": OCCUPANCY_GRID, "/clock": CLOCK, "/cmd_vel": TWIST}
"""The topics recorded from zenoh-bridge-ros2dds's bare keys, which carry no type."""

_CDR_KINDS = (CDR_HEADER[:2], b"\x00\x00")
"""The encapsulation kinds of plain CDR: little endian (what ROS 2 writes) and big endian."""

Log = Callable[[str], None]


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


@dataclass
class Ros2RecordStats:
    """What the recorder wrote and what it left out."""

    messages: int = 0
    """Messages written to the bag."""
    counts: dict[str, int] = field(default_factory=dict)
    """Messages written per topic."""
    types: dict[str, str] = field(default_factory=dict)
    """Each recorded topic's type."""
    skipped: dict[str, int] = field(default_factory=dict)
    """Samples not written, per ``<reason>: <type or key>``."""
    dropped: int = 0
    """Samples lost to the bounded queue (0 unless the recorder fell behind)."""

    def as_json(self) -> dict[str, object]:
        """The stats as a JSON object (the monitor's ``stopped`` line)."""
        return {"messages": self.messages, "counts": dict(self.counts),
                "types": dict(self.types), "skipped": dict(self.skipped),
                "dropped": self.dropped}


class Ros2BagRecorder:
    """Records one ROS domain's topics from a `WireBus` into a new rosbag2 folder.

    Construct it (the folder is created then: BadInputError if it exists), `start` it (its
    subscriptions are declared when that returns), then `run` it until ``stop`` is set.
    """

    def __init__(self, bus: WireBus, path: Path, *, domain: int = 0,
                 style: KeyStyle = KeyStyle.RMW_ZENOH, types: Interfaces | None = None,
                 limit: int | None = None, clock_ns: Callable[[], int] = time.time_ns,
                 log: Log = _stderr) -> None:
        self.bus = bus
        self.path = path
        self.domain = domain
        self.style = style
        self.types = types or interfaces()
        self.limit = limit
        """Stop after this many messages are in the bag (None: when told)."""
        self.clock_ns = clock_ns
        self.log = log
        self.stats = Ros2RecordStats()
        self._stop: asyncio.Event | None = None
        self._bag = BagWriter(path, self.types)
        self._streams: list[ItemSubscription[WireSample]] = []
        self._live: LivelinessWatch | None = None
        self._offered: dict[tuple[str, str], Qos] = {}
        self._seen: set[tuple[str, str]] = set()
        self._bridge_keys = {t.lstrip("/"): t for t in BRIDGE_TOPICS}

    def start(self) -> None:
        """Declare the subscriptions (data keys and publishers' tokens)."""
        self._live = self.bus.watch_liveliness(f"{LIVELINESS_ROOT}/{self.domain}/**")
        self._streams.append(self.bus.subscribe_wire(f"{self.domain}/**", history=True,
                                                     maxsize=QUEUE))
        if self.style is KeyStyle.BRIDGE:
            for key in self._bridge_keys:
                self._streams.append(self.bus.subscribe_wire(key, history=True, maxsize=QUEUE))

    async def run(self, stop: asyncio.Event) -> Ros2RecordStats:
        """Record until ``stop`` is set, then close the bag; returns what was recorded.

        Reaching `limit` sets ``stop`` (so a caller sharing it stops too).
        """
        try:
            async with asyncio.TaskGroup() as tg:
                pumps = [tg.create_task(self._pump(s), name=f"rosbag-{s.key_expr}")
                         for s in self._streams]
                self._stop = stop
                await stop.wait()
                for task in pumps:
                    task.cancel()
            for stream in self._streams:
                await self._write_all(stream.take_ready())
        finally:
            await self.close()
        return self.stats

    async def close(self) -> None:
        """Stop receiving and finish the bag (idempotent)."""
        streams, self._streams = self._streams, []
        for stream in streams:
            self.stats.dropped += stream.dropped
            await stream.close()
        live, self._live = self._live, None
        if live is not None:
            await live.close()
        self._bag.close()

    async def _pump(self, stream: ItemSubscription[WireSample]) -> None:
        with contextlib.suppress(EOFError):
            while True:
                first = await stream.recv()
                await self._write_all([first, *stream.take_ready()])

    async def _write_all(self, samples: Sequence[WireSample]) -> None:
        for sample in samples:
            await self._write(sample, self.clock_ns())

    def _skip(self, reason: str, what: str) -> None:
        label = f"{reason}: {what}"
        n = self.stats.skipped.get(label, 0) + 1
        self.stats.skipped[label] = n
        if n == 1:
            self.log(f"rosbag: not recording {what} ({reason})")

    async def _write(self, sample: WireSample, stamp: int) -> None:
        if self.limit is not None and self.stats.messages >= self.limit:
            return
        if self.style is KeyStyle.BRIDGE and sample.key in self._bridge_keys:
            topic = self._bridge_keys[sample.key]
            ros_type = BRIDGE_TOPICS[topic]
        else:
            parsed = parse_data_key(sample.key)
            if parsed is None:
                self._skip("not a ROS 2 data key", sample.key)
                return
            topic, ros_type = parsed.topic, parsed.ros_type
        if not self.types.knows(ros_type):
            self._skip("unknown type", ros_type)
            return
        if len(sample.payload) < len(CDR_HEADER) or sample.payload[:2] not in _CDR_KINDS:
            self._skip("not CDR", f"{topic} ({ros_type})")
            return
        qos = None
        if (topic, ros_type) not in self._seen:
            qos = await self._offered_qos(topic, ros_type)
            self._seen.add((topic, ros_type))
        try:
            self._bag.write(topic, ros_type, stamp, sample.payload, qos)
        except CdrError:
            self._skip("no message definition", ros_type)
            return
        self.stats.messages += 1
        self.stats.counts[topic] = self.stats.counts.get(topic, 0) + 1
        self.stats.types[topic] = ros_type
        if self.limit is not None and self.stats.messages >= self.limit and self._stop:
            self._stop.set()

    async def _offered_qos(self, topic: str, ros_type: str) -> Qos | None:
        """The QoS a topic's publisher offers (its token), else `LATCHED_TOPICS`' (or None)."""
        await self._read_tokens()
        return self._offered.get((topic, ros_type), LATCHED_TOPICS.get(topic))

    async def _read_tokens(self) -> None:
        """Take every token event already queued (``recv(0)`` polls without waiting)."""
        if self._live is None:
            return
        while True:
            try:
                event = await self._live.recv(0)
            except (TimeoutError, EOFError):
                return
            token = parse_entity_token(event.key)
            if (event.alive and token is not None and token.kind is EntityKind.PUBLISHER
                    and token.domain == self.domain):
                self._offered[(token.topic, token.ros_type)] = token.qos

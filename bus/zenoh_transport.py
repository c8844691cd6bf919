"""The zenoh bus (the only module that imports zenoh): `ZenohTransport` over one zenoh session.

zenoh's Python API is synchronous and calls back on zenoh's own threads. Every callback here
only copies the sample's key and bytes and hands them to the event loop with
``loop.call_soon_threadsafe`` into a bounded drop-oldest stream (`bus.streams`), or, for a
batched raw subscription, keeps them for the loop to take on a timer; it never blocks, never
calls zenoh and never decodes. The session always closes (`close`, or leaving
``async with``), so no process hangs at exit. How sessions find each other (the 7447 hub
scheme, a user's JSON5 file) is `bus.config`'s job.

    async with await ZenohTransport.open(ZenohConfig()) as bus:
        await bus.publish(keys.pose, pose)
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import json
import threading
from collections.abc import Callable
from types import TracebackType
from typing import Any

import zenoh
import zenoh.ext

from bus import codec
from bus.config import OpenAttempt, ZenohConfig
from bus.errors import ConfigError
from bus.keyexpr import check_batch_s, check_expr, check_key
from bus.messages import Message
from bus.protocols import LivelinessEvent, WireQuery, WireSample
from bus.streams import ItemStream, QueueLivelinessWatch, QueueSubscription, RawQueueSubscription

MAX_PUBLISHERS = 256
"""Declared publishers kept per transport (one per key published on)."""


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    # zenoh appends source locations (" at /path/file.rs:61."); people do not need them.
    cut = text.find(" at /")
    return (text[:cut] if cut > 0 else text).rstrip(". ")


def _build_config(attempt: OpenAttempt, described: str) -> zenoh.Config:
    try:
        conf = zenoh.Config() if attempt.base_json5 is None else (
            zenoh.Config.from_json5(attempt.base_json5)
        )
    except (zenoh.ZError, ValueError, TypeError) as exc:
        raise ConfigError(f"{described}: rejected by zenoh: {_one_line(exc)}") from None
    for path, value in attempt.inserts:
        if attempt.base_json5 is not None and path == "connect/endpoints":
            value = _merged_endpoints(conf, value)
        try:
            conf.insert_json5(path, value)
        except (zenoh.ZError, ValueError, TypeError) as exc:
            detail = _one_line(exc)
            raise ConfigError(f"{described}: bad setting {path}={value}: {detail}") from None
    return conf


def _merged_endpoints(conf: zenoh.Config, value: str) -> str:
    try:
        existing = json.loads(conf.get_json("connect/endpoints"))
    except (zenoh.ZError, ValueError, TypeError):
        return value
    if isinstance(existing, list):
        return json.dumps([*existing, *json.loads(value)])
    return value


class ZenohToken:
    """A zenoh liveliness token."""

    def __init__(self, transport: ZenohTransport, key: str, token: Any) -> None:
        self.key = key
        self._transport = transport
        self._token: Any = token

    async def undeclare(self) -> None:
        """Withdraw the token (idempotent)."""
        self.drop()

    def drop(self) -> None:
        """Withdraw synchronously (used by close)."""
        token, self._token = self._token, None
        if token is not None:
            self._transport.tokens.discard(self)
            # A closed session has withdrawn it already.
            with contextlib.suppress(zenoh.ZError):
                token.undeclare()


class _Batch:
    """The samples of one batched raw subscription.

    Collected on zenoh's threads under a lock, delivered on the loop every ``period`` seconds
    (a timer) or when the consumer pulls.
    """

    def __init__(self, loop: asyncio.AbstractEventLoop, period: float,
                 deliver: Callable[[str, bytes], None]) -> None:
        self._items: list[tuple[str, bytes]] = []
        self._lock = threading.Lock()
        self._loop = loop
        self._period = period
        self._deliver = deliver
        self._timer: asyncio.TimerHandle | None = loop.call_later(period, self._tick)

    def add(self, key: str, payload: bytes) -> None:
        """Keep one sample (zenoh threads)."""
        with self._lock:
            self._items.append((key, payload))

    def pull(self) -> None:
        """Deliver what was kept, in arrival order (event-loop thread)."""
        with self._lock:
            items, self._items = self._items, []
        for key, payload in items:
            self._deliver(key, payload)

    def _tick(self) -> None:
        self.pull()
        if self._timer is not None:
            self._timer = self._loop.call_later(self._period, self._tick)

    def cancel(self) -> None:
        """Stop the timer (what is kept is still delivered by a last `pull`)."""
        timer, self._timer = self._timer, None
        if timer is not None:
            timer.cancel()


class ZenohWirePublisher:
    """A `bus.protocols.WirePublisher`: a zenoh publisher (advanced, with a cache, when asked)."""

    def __init__(self, key: str, publisher: Any) -> None:
        self.key = key
        self._pub: Any = publisher

    def put(self, payload: bytes, attachment: bytes | None = None) -> None:
        """Send one sample with its attachment."""
        pub = self._pub
        if pub is None:
            raise RuntimeError(f"publisher on {self.key} is undeclared")
        pub.put(payload, attachment=attachment)

    def undeclare(self) -> None:
        """Withdraw the publisher (idempotent)."""
        pub, self._pub = self._pub, None
        if pub is not None:
            with contextlib.suppress(zenoh.ZError):
                pub.undeclare()


class ZenohWireQuery:
    """A `bus.protocols.WireQuery` over a zenoh query, answered once (then released)."""

    __slots__ = ("_query", "attachment", "key", "payload")

    def __init__(self, query: Any) -> None:
        self._query: Any = query
        self.key = str(query.key_expr)
        self.payload = query.payload.to_bytes() if query.payload is not None else b""
        att = query.attachment
        self.attachment = att.to_bytes() if att is not None else None

    def reply(self, payload: bytes, attachment: bytes | None = None) -> None:
        """Send the reply on the query's key and finish the query (later calls do nothing)."""
        query, self._query = self._query, None
        if query is None:
            return
        with contextlib.suppress(zenoh.ZError):
            query.reply(query.key_expr, payload, attachment=attachment)
        # Dropping the query tells the querier that no more replies come.
        with contextlib.suppress(zenoh.ZError, AttributeError):
            query.drop()


def _wire_sample(sample: zenoh.Sample) -> WireSample:
    att = sample.attachment
    return WireSample(key=str(sample.key_expr), payload=sample.payload.to_bytes(),
                      attachment=att.to_bytes() if att is not None else None)


class ZenohTransport:
    """A `bus.protocols.Transport` over one zenoh session (open it with `ZenohTransport.open`)."""

    def __init__(
        self,
        session: zenoh.Session,
        loop: asyncio.AbstractEventLoop,
        role: str,
        config: ZenohConfig,
    ) -> None:
        self.session = session
        self.role = role
        """"hub" when this process listens on the hub endpoint, "member" or "file" otherwise."""
        self.config = config
        self.subscriptions: dict[QueueSubscription | RawQueueSubscription, Any] = {}
        self.watches: dict[QueueLivelinessWatch, Any] = {}
        self.tokens: set[ZenohToken] = set()
        self._publishers: dict[str, Any] = {}
        self._loop = loop
        self._closed = False
        self._pending: list[tuple[Callable[..., None], tuple[Any, ...]]] = []
        self._pending_lock = threading.Lock()
        self._batches: dict[RawQueueSubscription, _Batch] = {}
        self._wire: dict[ItemStream[Any], Any] = {}
        self._wire_publishers: set[ZenohWirePublisher] = set()

    @classmethod
    async def open(cls, config: ZenohConfig | None = None) -> ZenohTransport:
        """Open a session following ``config`` (default: the loopback hub scheme on 7447).

        Raises:
            ConfigError: zenoh rejected the configuration or could not open a session.
        """
        config = config or ZenohConfig()
        loop = asyncio.get_running_loop()
        attempts = config.attempts()
        described = config.describe()
        for i, attempt in enumerate(attempts):
            conf = _build_config(attempt, described)
            try:
                # zenoh.open can wait (up to ~0.5 s) for a first connection: keep the loop free.
                session = await asyncio.to_thread(zenoh.open, conf)
            except zenoh.ZError as exc:
                message = _one_line(exc)
                listen_failed = "listener" in message or "in use" in message
                if attempt.fallback_on_listen_error and listen_failed and i + 1 < len(attempts):
                    continue
                raise ConfigError(f"cannot open the bus ({described}): {message}") from None
            return cls(session, loop, attempt.role, config)
        raise ConfigError(f"cannot open the bus ({described}): no configuration to try")

    # --- callbacks (zenoh threads): copy, hand over, never block -----------------------------

    def _handoff(self, fn: Callable[..., None], *args: Any) -> None:
        # Batched: samples arriving while a drain is already scheduled join its batch, so a
        # burst (scan, odom, clock and walkers of one period) wakes the loop once instead of
        # once per sample. Order is kept (one list, appended under the lock).
        with self._pending_lock:
            self._pending.append((fn, args))
            if len(self._pending) > 1:
                return
        # A closed loop means the process is shutting down: drop the item.
        with contextlib.suppress(RuntimeError):
            self._loop.call_soon_threadsafe(self._drain)

    def _drain(self) -> None:
        with self._pending_lock:
            batch, self._pending = self._pending, []
        for fn, args in batch:
            fn(*args)

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("transport is closed")

    # --- Transport ---------------------------------------------------------------------------

    def _publisher(self, key: str) -> Any:
        pub = self._publishers.get(key)
        if pub is None:
            if len(self._publishers) >= MAX_PUBLISHERS:
                oldest = next(iter(self._publishers))
                self._publishers.pop(oldest).undeclare()
            # express: send at once instead of batching (latency over throughput; rates are low).
            # BLOCK: when the link's send queue is full, wait instead of dropping. zenoh's
            # default (DROP after 1 ms) loses the third of three quick puts on a busy machine.
            # The encoding tells outside zenoh tools (bridges, z_sub) that payloads are JSON.
            pub = self.session.declare_publisher(
                key,
                encoding=zenoh.Encoding.APPLICATION_JSON,
                express=True,
                congestion_control=zenoh.CongestionControl.BLOCK,
            )
            self._publishers[key] = pub
        return pub

    async def publish(self, key: str, msg: Message) -> None:
        """Encode and publish one message."""
        await self.publish_raw(key, codec.encode(msg))

    async def publish_raw(self, key: str, payload: bytes) -> None:
        """Publish bytes as they are."""
        self._check_open()
        # A key with a publisher was checked when it was declared: check new keys only.
        pub = self._publishers.get(key)
        if pub is None:
            pub = self._publisher(check_key(key))
        pub.put(bytes(payload))

    def subscribe(
        self, key_expr: str, *, expected: type | None = None, maxsize: int = 256
    ) -> QueueSubscription:
        """Subscribe to a key expression (see `bus.protocols`)."""
        self._check_open()
        check_expr(key_expr)
        sub = QueueSubscription(key_expr, expected=expected, maxsize=maxsize,
                                on_close=lambda: self._forget(sub))
        self._declare_subscriber(key_expr, sub, functools.partial(self._handoff, sub.deliver))
        return sub

    def subscribe_raw(self, key_expr: str, *, maxsize: int = 256,
                      batch_s: float | None = None) -> RawQueueSubscription:
        """Subscribe to payloads as sent (see `bus.protocols`).

        With ``batch_s`` the callback only keeps the sample (`_Batch`); the loop takes the
        batch on a timer or when the consumer takes or waits, instead of one
        ``call_soon_threadsafe`` wake-up per burst: at simulator rates (~2,400 samples per
        wall second) that halves the subscriber's CPU (docs/benchmarks.md).
        """
        self._check_open()
        check_expr(key_expr)
        if batch_s is None:
            sub = RawQueueSubscription(key_expr, maxsize, lambda: self._forget(sub))
            self._declare_subscriber(key_expr, sub,
                                     functools.partial(self._handoff, sub.deliver))
            return sub
        check_batch_s(batch_s)
        sub = RawQueueSubscription(key_expr, maxsize, lambda: self._forget(sub),
                                   pull=lambda: batch.pull())
        batch = _Batch(self._loop, batch_s, sub.deliver)
        self._batches[sub] = batch
        self._declare_subscriber(key_expr, sub, batch.add)
        return sub

    def _declare_subscriber(self, key_expr: str, sub: QueueSubscription | RawQueueSubscription,
                            on_put: Callable[[str, bytes], None]) -> None:
        """Call `on_put(key, payload bytes)` for every put on `key_expr`, on zenoh's thread.

        `_handoff` takes it to the loop; a `_Batch` keeps it for the loop to pull.
        """
        put = zenoh.SampleKind.PUT

        def on_sample(sample: zenoh.Sample) -> None:
            if sample.kind == put:
                on_put(str(sample.key_expr), sample.payload.to_bytes())

        self.subscriptions[sub] = self.session.declare_subscriber(key_expr, on_sample)

    def _forget(self, sub: QueueSubscription | RawQueueSubscription) -> None:
        """Undeclare the zenoh subscriber behind a closed subscription."""
        zsub = self.subscriptions.pop(sub, None)
        if zsub is not None:
            zsub.undeclare()
        batch = self._batches.pop(sub, None) if isinstance(sub, RawQueueSubscription) else None
        if batch is not None:
            batch.cancel()

    async def wait_for_subscribers(self, key: str, timeout: float) -> bool:
        """Wait until a subscriber somewhere matches ``key``; False on timeout."""
        self._check_open()
        pub = self._publisher(check_key(key))
        if pub.matching_status.matching:
            return True
        matched = asyncio.Event()

        def on_status(status: zenoh.MatchingStatus) -> None:
            if status.matching:
                self._handoff(matched.set)

        listener = pub.declare_matching_listener(on_status)
        try:
            if pub.matching_status.matching:
                return True
            await asyncio.wait_for(matched.wait(), timeout)
            return True
        except TimeoutError:
            return False
        finally:
            listener.undeclare()

    async def declare_token(self, key: str) -> ZenohToken:
        """Declare a liveliness token."""
        self._check_open()
        token = ZenohToken(self, key, self.session.liveliness().declare_token(check_key(key)))
        self.tokens.add(token)
        return token

    def watch_liveliness(
        self, key_expr: str, *, history: bool = True, maxsize: int = 1024
    ) -> QueueLivelinessWatch:
        """Watch tokens matching ``key_expr`` (history reports those already alive)."""
        self._check_open()
        check_expr(key_expr)

        def forget() -> None:
            zsub = self.watches.pop(watch, None)
            if zsub is not None:
                zsub.undeclare()

        watch = QueueLivelinessWatch(key_expr, maxsize, forget)
        deliver = watch.deliver
        put = zenoh.SampleKind.PUT

        def on_sample(sample: zenoh.Sample) -> None:
            event = LivelinessEvent(key=str(sample.key_expr), alive=sample.kind == put)
            self._handoff(deliver, event)

        self.watches[watch] = self.session.liveliness().declare_subscriber(
            key_expr, on_sample, history=history
        )
        return watch

    # --- WireBus: attachments, caches, queryables (bus.ros2) ---------------------------------

    @property
    def zid(self) -> str:
        """This session's zenoh id, as hex."""
        return str(self.session.info.zid())

    def declare_wire_publisher(self, key: str, *, cache: int = 0) -> ZenohWirePublisher:
        """A publisher of samples with attachments; ``cache`` > 0: an advanced publisher.

        The advanced publisher keeps the last ``cache`` samples and announces itself
        (publisher detection), so an advanced subscriber with history that joins later gets
        them: ROS 2's transient-local durability as rmw_zenoh maps it.
        """
        self._check_open()
        check_key(key)
        pub: Any
        if cache > 0:
            try:
                pub = zenoh.ext.declare_advanced_publisher(
                    self.session, key, cache=zenoh.ext.CacheConfig(cache),
                    publisher_detection=True, congestion_control=zenoh.CongestionControl.BLOCK)
            except zenoh.ZError as exc:
                if "timestamping" not in str(exc):
                    raise
                raise ConfigError(
                    f"{self.config.describe()}: a publisher that keeps samples for late "
                    "joiners (ROS 2's transient local) needs timestamping: add "
                    '"timestamping": {"enabled": true} to the zenoh config') from None
        else:
            pub = self.session.declare_publisher(
                key, express=True, congestion_control=zenoh.CongestionControl.BLOCK)
        wire = ZenohWirePublisher(key, pub)
        self._wire_publishers.add(wire)
        return wire

    def subscribe_wire(self, key_expr: str, *, history: bool = False,
                       maxsize: int = 256) -> ItemStream[WireSample]:
        """Every put on ``key_expr`` as a `WireSample`; ``history``: an advanced subscriber.

        With history the subscriber also asks the caches of advanced publishers, those alive
        now and those that appear later, for the samples they keep.
        """
        self._check_open()
        check_expr(key_expr)
        stream: ItemStream[WireSample] = ItemStream(key_expr, maxsize,
                                                    lambda: self._forget_wire(stream))
        deliver = stream.deliver
        put = zenoh.SampleKind.PUT

        def on_sample(sample: zenoh.Sample) -> None:
            if sample.kind == put:
                self._handoff(deliver, _wire_sample(sample))

        zsub: Any
        if history:
            zsub = zenoh.ext.declare_advanced_subscriber(
                self.session, key_expr, on_sample,
                history=zenoh.ext.HistoryConfig(detect_late_publishers=True))
        else:
            zsub = self.session.declare_subscriber(key_expr, on_sample)
        self._wire[stream] = zsub
        return stream

    def declare_queryable(self, key: str, *, maxsize: int = 64) -> ItemStream[WireQuery]:
        """Queries on ``key`` as `ZenohWireQuery` items for the loop to answer."""
        self._check_open()
        check_key(key)
        stream: ItemStream[WireQuery] = ItemStream(key, maxsize,
                                                        lambda: self._forget_wire(stream))
        deliver = stream.deliver

        def on_query(query: zenoh.Query) -> None:
            self._handoff(deliver, ZenohWireQuery(query))

        self._wire[stream] = self.session.declare_queryable(key, on_query, complete=True)
        return stream

    async def query(self, key: str, payload: bytes, attachment: bytes | None = None,
                    timeout: float = 5.0) -> list[WireSample]:
        """One query on ``key``; its good replies within ``timeout`` seconds (off the loop)."""
        self._check_open()
        check_key(key)

        def ask() -> list[WireSample]:
            replies = self.session.get(key, payload=payload, attachment=attachment,
                                       timeout=timeout)
            return [_wire_sample(r.ok) for r in replies if r.ok is not None]

        return await asyncio.to_thread(ask)

    def _forget_wire(self, stream: ItemStream[Any]) -> None:
        entity = self._wire.pop(stream, None)
        if entity is not None:
            with contextlib.suppress(zenoh.ZError):
                entity.undeclare()

    async def close(self) -> None:
        """Withdraw tokens, end subscriptions and watches, close the session (idempotent)."""
        if self._closed:
            return
        self._closed = True
        for token in tuple(self.tokens):
            token.drop()
        for batch in self._batches.values():
            batch.pull()  # what arrived before the close is still taken
            batch.cancel()
        self._batches.clear()
        for sub in self.subscriptions:
            sub._finish()
        for watch in self.watches:
            watch._finish()
        for stream in self._wire:
            stream._finish()
        for wire in tuple(self._wire_publishers):
            wire.undeclare()
        self._wire.clear()
        self._wire_publishers.clear()
        self.subscriptions.clear()
        self.watches.clear()
        self._publishers.clear()
        # Closing undeclares everything the session declared; off the loop so callbacks that
        # are in flight can still hand over (they are dropped: the streams are finished).
        await asyncio.to_thread(self.session.close)

    async def __aenter__(self) -> ZenohTransport:
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        await self.close()

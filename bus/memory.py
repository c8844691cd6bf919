"""An in-process bus: `MemoryHub` joins any number of `MemoryTransport`s on one event loop.

It keeps the zenoh transport's semantics (key expressions, bounded drop-oldest queues, bad
payloads as data, liveliness with history, idempotent close) so code tested against it runs
unchanged over zenoh. Payloads go through `bus.codec` both ways, exactly as on the wire.
Closing a transport withdraws its tokens, which is how tests simulate a process dying.

    hub = MemoryHub()
    async with MemoryTransport(hub) as sim, MemoryTransport(hub) as runtime:
        sub = runtime.subscribe(keys.pose)
        await sim.publish(keys.pose, pose)
        key, msg = await sub.recv(timeout=1.0)
"""

from __future__ import annotations

import asyncio
import itertools
from types import TracebackType

from bus import codec
from bus.keyexpr import check_batch_s, check_expr, check_key, matches
from bus.messages import Message
from bus.protocols import LivelinessEvent
from bus.streams import QueueLivelinessWatch, QueueSubscription, RawQueueSubscription

AnySubscription = QueueSubscription | RawQueueSubscription


class MemoryHub:
    """The shared switchboard of in-process transports (one per simulated bus)."""

    def __init__(self) -> None:
        self.subscriptions: set[AnySubscription] = set()
        self.watches: set[tuple[QueueLivelinessWatch, str]] = set()
        self.tokens: dict[int, str] = {}
        self._ids = itertools.count()
        self._changed = asyncio.Event()

    def route(self, key: str, payload: bytes) -> None:
        """Deliver one payload to every matching subscription."""
        for sub in tuple(self.subscriptions):
            if matches(sub.key_expr, key):
                sub.deliver(key, payload)

    def add_subscription(self, sub: AnySubscription) -> None:
        """Register a subscription and wake `wait_for_subscribers` callers."""
        self.subscriptions.add(sub)
        self._changed.set()

    def has_subscriber(self, key: str) -> bool:
        """True when some subscription matches ``key``."""
        return any(matches(s.key_expr, key) for s in self.subscriptions)

    async def changed(self) -> None:
        """Wait for the next new subscription."""
        self._changed.clear()
        await self._changed.wait()

    def add_token(self, key: str) -> int:
        """Declare a token; returns its id."""
        token_id = next(self._ids)
        self.tokens[token_id] = key
        self._notify(key, alive=True)
        return token_id

    def drop_token(self, token_id: int) -> None:
        """Withdraw a token (no-op if already gone)."""
        key = self.tokens.pop(token_id, None)
        if key is not None:
            self._notify(key, alive=False)

    def _notify(self, key: str, *, alive: bool) -> None:
        for watch, expr in tuple(self.watches):
            if matches(expr, key):
                watch.deliver(LivelinessEvent(key=key, alive=alive))


class MemoryToken:
    """A liveliness token of a `MemoryTransport`."""

    def __init__(self, transport: MemoryTransport, key: str) -> None:
        self.key = key
        self._transport = transport
        self._id: int | None = transport.hub.add_token(key)

    async def undeclare(self) -> None:
        """Withdraw the token (idempotent)."""
        self.drop()

    def drop(self) -> None:
        """Withdraw synchronously (used by close)."""
        token_id, self._id = self._id, None
        if token_id is not None:
            self._transport.hub.drop_token(token_id)
            self._transport.tokens.discard(self)


class MemoryTransport:
    """A `bus.protocols.Transport` on a `MemoryHub` (same event loop only)."""

    def __init__(self, hub: MemoryHub) -> None:
        self.hub = hub
        self.subscriptions: set[AnySubscription] = set()
        self.watches: set[QueueLivelinessWatch] = set()
        self.tokens: set[MemoryToken] = set()
        self._closed = False

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("transport is closed")

    async def publish(self, key: str, msg: Message) -> None:
        """Encode and deliver one message to every matching subscription."""
        await self.publish_raw(key, codec.encode(msg))

    async def publish_raw(self, key: str, payload: bytes) -> None:
        """Deliver bytes as they are."""
        self._check_open()
        self.hub.route(check_key(key), bytes(payload))

    def subscribe(
        self, key_expr: str, *, expected: type | None = None, maxsize: int = 256
    ) -> QueueSubscription:
        """Subscribe to a key expression (see `bus.protocols`)."""
        self._check_open()
        check_expr(key_expr)

        def forget() -> None:
            self.subscriptions.discard(sub)
            self.hub.subscriptions.discard(sub)

        sub = QueueSubscription(key_expr, expected=expected, maxsize=maxsize, on_close=forget)
        self.subscriptions.add(sub)
        self.hub.add_subscription(sub)
        return sub

    def subscribe_raw(self, key_expr: str, *, maxsize: int = 256,
                      batch_s: float | None = None) -> RawQueueSubscription:
        """Subscribe to payloads as sent (see `bus.protocols`).

        In one process every put is delivered on the loop at once: ``batch_s`` changes nothing,
        but is checked as the zenoh transport checks it.
        """
        self._check_open()
        check_expr(key_expr)
        if batch_s is not None:
            check_batch_s(batch_s)

        def forget() -> None:
            self.subscriptions.discard(sub)
            self.hub.subscriptions.discard(sub)

        sub = RawQueueSubscription(key_expr, maxsize, forget)
        self.subscriptions.add(sub)
        self.hub.add_subscription(sub)
        return sub

    async def wait_for_subscribers(self, key: str, timeout: float) -> bool:
        """Wait until a subscription matches ``key``; False on timeout."""
        check_key(key)

        async def wait() -> None:
            while not self.hub.has_subscriber(key):
                await self.hub.changed()

        try:
            await asyncio.wait_for(wait(), timeout)
        except TimeoutError:
            return False
        return True

    async def declare_token(self, key: str) -> MemoryToken:
        """Declare a liveliness token."""
        self._check_open()
        token = MemoryToken(self, check_key(key))
        self.tokens.add(token)
        return token

    def watch_liveliness(
        self, key_expr: str, *, history: bool = True, maxsize: int = 1024
    ) -> QueueLivelinessWatch:
        """Watch tokens matching ``key_expr``."""
        self._check_open()
        check_expr(key_expr)

        def forget() -> None:
            self.watches.discard(watch)
            self.hub.watches.discard(entry)

        watch = QueueLivelinessWatch(key_expr, maxsize, forget)
        entry = (watch, key_expr)
        if history:
            for key in sorted(set(self.hub.tokens.values())):
                if matches(key_expr, key):
                    watch.deliver(LivelinessEvent(key=key, alive=True))
        self.watches.add(watch)
        self.hub.watches.add(entry)
        return watch

    async def close(self) -> None:
        """Withdraw tokens and end subscriptions and watches (idempotent)."""
        if self._closed:
            return
        self._closed = True
        for sub in tuple(self.subscriptions):
            self.hub.subscriptions.discard(sub)
            sub._finish()
        self.hub.watches = {(w, e) for (w, e) in self.hub.watches if w not in self.watches}
        for watch in tuple(self.watches):
            watch._finish()
        for token in tuple(self.tokens):
            token.drop()
        self.subscriptions.clear()
        self.watches.clear()

    async def __aenter__(self) -> MemoryTransport:
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        await self.close()

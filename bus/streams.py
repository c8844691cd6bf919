"""Bounded drop-oldest streams on the asyncio loop, and the Subscription/LivelinessWatch on them.

Both transports feed these from the event loop's thread only (zenoh's callbacks hop over with
``loop.call_soon_threadsafe``, or are collected and pulled on the loop for a batched raw
subscription), so nothing here needs a lock.
"""

from __future__ import annotations

import asyncio
from collections import deque
from collections.abc import Callable
from typing import Generic, Self, TypeVar

from bus import codec
from bus.errors import PayloadError
from bus.protocols import BadPayload, LivelinessEvent, Received

T = TypeVar("T")

MAX_BAD_PAYLOAD = 4096
"""Bytes of a bad payload kept in `BadPayload.payload`."""


class BoundedStream(Generic[T]):
    """A queue of at most ``maxsize`` items that drops the oldest when full; ends on `finish`."""

    def __init__(self, maxsize: int) -> None:
        if maxsize < 1:
            raise ValueError(f"maxsize must be at least 1, not {maxsize}")
        self._items: deque[T] = deque(maxlen=maxsize)
        self._ready = asyncio.Event()
        self._finished = False
        self.dropped = 0
        """Items dropped because the consumer was behind."""

    @property
    def finished(self) -> bool:
        """True once `finish` was called (queued items may remain)."""
        return self._finished

    def push(self, item: T) -> None:
        """Append an item, dropping the oldest when full (event-loop thread only)."""
        if self._finished:
            return
        if len(self._items) == self._items.maxlen:
            self.dropped += 1
        self._items.append(item)
        self._ready.set()

    def finish(self) -> None:
        """No more items will come; consumers drain what is queued, then stop."""
        self._finished = True
        self._ready.set()

    def pending(self) -> int:
        """Items queued now."""
        return len(self._items)

    def get_nowait(self) -> T:
        """The oldest queued item (IndexError when none is queued)."""
        return self._items.popleft()

    async def get(self) -> T:
        """The next item; raises EOFError once finished and drained."""
        while not self._items:
            if self._finished:
                raise EOFError("stream closed")
            self._ready.clear()
            await self._ready.wait()
        return self._items.popleft()


def _poll_empty(stream: BoundedStream[T], timeout: float | None) -> None:
    """Raise at once for a poll (``timeout <= 0``) of an empty stream: EOF or nothing yet."""
    if timeout is not None and timeout <= 0:
        if stream.finished:
            raise EOFError("stream closed")
        raise TimeoutError


class _StreamBase(Generic[T]):
    """The bounded queue behind a subscription or a watch, and the three ways to take from it.

    ``pull``, where the transport batches, delivers what the transport holds for this stream;
    it is called before every take and wait, so nothing that arrived is left behind.
    """

    def __init__(self, key_expr: str, maxsize: int, on_close: Callable[[], None],
                 pull: Callable[[], None] | None = None) -> None:
        self.key_expr = key_expr
        self._stream: BoundedStream[T] = BoundedStream(maxsize)
        self._on_close: Callable[[], None] | None = on_close
        self._pull = pull

    def _pull_pending(self) -> None:
        if self._pull is not None:
            self._pull()

    async def _next_item(self) -> T:
        """The next item for ``__anext__`` (StopAsyncIteration once closed and drained)."""
        self._pull_pending()
        try:
            return await self._stream.get()
        except EOFError:
            raise StopAsyncIteration from None

    def _take_items(self) -> list[T]:
        """Every item queued now, oldest first, without waiting or yielding."""
        self._pull_pending()
        out = []
        while self._stream.pending():
            out.append(self._stream.get_nowait())
        return out

    async def _recv_item(self, timeout: float | None) -> T:
        """The next item within ``timeout`` s (TimeoutError); EOFError once closed.

        ``timeout=0`` polls: an item already queued, else TimeoutError at once, without
        yielding to the event loop.
        """
        self._pull_pending()
        if self._stream.pending():  # fast path: no timer, no task
            return self._stream.get_nowait()
        _poll_empty(self._stream, timeout)
        async with asyncio.timeout(timeout):  # a timer only, no task (unlike wait_for)
            return await self._stream.get()

    @property
    def dropped(self) -> int:
        """Items lost to the bounded queue so far."""
        return self._stream.dropped

    def pending(self) -> int:
        """Items queued now and not yet received."""
        return self._stream.pending()

    def _finish(self) -> None:
        """End iteration without calling back the transport (the transport is closing)."""
        self._on_close = None
        self._stream.finish()

    async def close(self) -> None:
        """Stop receiving (idempotent)."""
        callback, self._on_close = self._on_close, None
        self._stream.finish()
        if callback is not None:
            callback()

    def __aiter__(self) -> Self:
        return self

    async def __aenter__(self) -> Self:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()


class _PayloadStream(_StreamBase[tuple[str, bytes]]):
    def deliver(self, key: str, payload: bytes) -> None:
        """Queue one raw payload (event-loop thread only)."""
        self._stream.push((key, payload))


class QueueSubscription(_PayloadStream):
    """A `bus.protocols.Subscription` over raw payloads, decoded as the consumer takes them."""

    def __init__(
        self,
        key_expr: str,
        *,
        expected: type | None,
        maxsize: int,
        on_close: Callable[[], None],
    ) -> None:
        super().__init__(key_expr, maxsize, on_close)
        self.expected = expected

    def _decode(self, key: str, payload: bytes) -> Received:
        try:
            return key, codec.decode(payload, self.expected)
        except PayloadError as exc:
            return key, BadPayload(key=key, error=str(exc), payload=payload[:MAX_BAD_PAYLOAD])

    async def __anext__(self) -> Received:
        return self._decode(*await self._next_item())

    def take_ready(self) -> list[Received]:
        """Every item queued now, oldest first, without waiting or yielding (maybe none)."""
        return [self._decode(key, payload) for key, payload in self._take_items()]

    async def recv(self, timeout: float | None = None) -> Received:
        """The next item within ``timeout`` seconds (TimeoutError); EOFError once closed.

        ``timeout=0`` polls: an item already queued, else TimeoutError at once, without
        yielding to the event loop (so a consumer can take what arrived before another
        subscription's item, in arrival order).
        """
        return self._decode(*await self._recv_item(timeout))


class RawQueueSubscription(_PayloadStream):
    """A `bus.protocols.RawSubscription`: payloads exactly as they were sent, never decoded.

    What recorders and bridges take: the bytes go into a recording unchanged, and whoever wants
    the message decodes it (`bus.codec.decode`). ``pull`` is the transport's batch, where it
    batches (`bus.protocols.Transport.subscribe_raw`'s ``batch_s``; `_StreamBase`).
    """

    async def __anext__(self) -> tuple[str, bytes]:
        return await self._next_item()

    def take_ready(self) -> list[tuple[str, bytes]]:
        """Every item queued now, oldest first, without waiting or yielding (maybe none)."""
        return self._take_items()

    async def recv(self, timeout: float | None = None) -> tuple[str, bytes]:
        """The next ``(key, payload)`` within ``timeout`` s (TimeoutError); EOFError once closed."""
        return await self._recv_item(timeout)


class QueueLivelinessWatch(_StreamBase[LivelinessEvent]):
    """A `bus.protocols.LivelinessWatch` over a bounded stream."""

    def deliver(self, event: LivelinessEvent) -> None:
        """Queue one event (event-loop thread only)."""
        self._stream.push(event)

    async def __anext__(self) -> LivelinessEvent:
        return await self._next_item()

    async def recv(self, timeout: float | None = None) -> LivelinessEvent:
        """The next event within ``timeout`` seconds (TimeoutError); EOFError once closed."""
        return await self._recv_item(timeout)


class ItemStream(_StreamBase[T]):
    """A bounded drop-oldest stream of plain items (ROS 2 wire samples and queries)."""

    def deliver(self, item: T) -> None:
        """Queue one item (event-loop thread only)."""
        self._stream.push(item)

    async def __anext__(self) -> T:
        return await self._next_item()

    def take_ready(self) -> list[T]:
        """Every item queued now, oldest first, without waiting or yielding (maybe none)."""
        return self._take_items()

    async def recv(self, timeout: float | None = None) -> T:
        """The next item within ``timeout`` seconds (TimeoutError); EOFError once closed."""
        return await self._recv_item(timeout)

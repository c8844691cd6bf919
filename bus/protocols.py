"""What a bus transport offers every process: typed publish/subscribe and liveliness, async.

Two implementations pass one conformance suite (tests/contract/test_transport_contract.py):
`bus.memory.MemoryTransport` (in-process, for tests) and `bus.zenoh_transport.ZenohTransport`.

Semantics every transport keeps:

* ``publish(key, msg)`` encodes with `bus.codec` (a bad value raises `PayloadError` at the
  sender); ``key`` is concrete (no wildcards). Sending is reliable: over zenoh a full link
  queue makes ``publish`` wait briefly rather than drop (congestion control BLOCK).
* ``subscribe(key_expr)`` returns a `Subscription` at once: an async iterator of
  ``(key, item)`` where ``item`` is the decoded message, or a `BadPayload` when the payload did
  not decode (reported as data; the subscription carries on). Key expressions follow zenoh:
  chunks separated by ``/``, ``*`` is exactly one chunk, ``**`` any number of chunks (zero
  included), ``$*`` any part of one chunk.
* Queues are bounded and **drop the oldest** item when full (a slow consumer loses stale
  sensor data, never blocks the producer or zenoh's threads); `Subscription.dropped` counts
  losses. Decoding happens when the consumer takes an item, so dropped items cost nothing.
* Liveliness: ``declare_token(key)`` makes ``key`` alive while the token (and its process)
  lives; ``watch_liveliness(expr)`` yields `LivelinessEvent` (alive True on appearance, False
  on disappearance: token undeclared, transport closed or process dead), with the tokens
  already alive reported first when ``history`` is True.
* ``subscribe_raw(key_expr)`` is the same stream undecoded: ``(key, payload)`` with the bytes
  exactly as they were sent (what a recorder writes).
* ``close()`` is idempotent and quick: it ends every subscription's and watch's iteration
  (after the items already queued), undeclares the tokens and releases the session. A
  transport is an async context manager that closes on exit.

Declarations propagate asynchronously between processes: use ``wait_for_subscribers(key)``
before publishing something that must not be missed by a subscriber that is starting up.
"""

from __future__ import annotations

from collections.abc import AsyncIterator, Sequence
from dataclasses import dataclass
from types import TracebackType
from typing import Protocol, TypeVar, runtime_checkable

from bus.messages import Message


@dataclass(frozen=True, slots=True)
class BadPayload:
    """A payload that arrived but did not decode: reported to the subscriber, not raised."""

    key: str
    """The key it arrived on."""
    error: str
    """The codec's one-line reason (a `PayloadError` message)."""
    payload: bytes
    """The payload as received (at most the first 4 KiB)."""


Received = tuple[str, Message | BadPayload]
"""What a subscription yields: the concrete key and the message (or the bad payload)."""


@dataclass(frozen=True, slots=True)
class LivelinessEvent:
    """A liveliness token appeared (alive=True) or disappeared (alive=False)."""

    key: str
    """The token's key, e.g. ``krr/robot1/alive/sim``."""
    alive: bool
    """True when it appeared, False when it went away."""


@runtime_checkable
class Subscription(Protocol):
    """A bounded, drop-oldest stream of received messages (see the module docstring)."""

    key_expr: str

    @property
    def dropped(self) -> int:
        """Items lost to the bounded queue so far."""
        ...

    def __aiter__(self) -> AsyncIterator[Received]:
        """Iterate until the subscription or its transport is closed."""
        ...

    async def __anext__(self) -> Received:
        """The next item; raises StopAsyncIteration once closed and drained."""
        ...

    def pending(self) -> int:
        """Items queued now and not yet received."""
        ...

    def take_ready(self) -> list[Received]:
        """Every item queued now, oldest first, without waiting or yielding (maybe none)."""
        ...

    async def recv(self, timeout: float | None = None) -> Received:
        """The next item within ``timeout`` seconds (TimeoutError); EOFError once closed."""
        ...

    async def close(self) -> None:
        """Stop receiving (idempotent)."""
        ...


@runtime_checkable
class RawSubscription(Protocol):
    """Like `Subscription`, but yields ``(key, payload)`` with the bytes exactly as sent."""

    key_expr: str

    @property
    def dropped(self) -> int:
        """Items lost to the bounded queue so far."""
        ...

    def __aiter__(self) -> AsyncIterator[tuple[str, bytes]]:
        """Iterate until the subscription or its transport is closed."""
        ...

    async def __anext__(self) -> tuple[str, bytes]:
        """The next item; raises StopAsyncIteration once closed and drained."""
        ...

    def take_ready(self) -> list[tuple[str, bytes]]:
        """Every item queued now, oldest first, without waiting (maybe none)."""
        ...

    async def recv(self, timeout: float | None = None) -> tuple[str, bytes]:
        """The next item within ``timeout`` seconds (TimeoutError); EOFError once closed."""
        ...

    async def close(self) -> None:
        """Stop receiving (idempotent)."""
        ...


T_co = TypeVar("T_co", covariant=True)


@runtime_checkable
class ItemSubscription(Protocol[T_co]):
    """A bounded drop-oldest stream of plain items (wire samples, queries)."""

    key_expr: str

    @property
    def dropped(self) -> int:
        """Items lost to the bounded queue so far."""
        ...

    def __aiter__(self) -> AsyncIterator[T_co]:
        """Iterate until the stream or its transport is closed."""
        ...

    async def __anext__(self) -> T_co:
        """The next item; raises StopAsyncIteration once closed and drained."""
        ...

    def take_ready(self) -> Sequence[T_co]:
        """Every item queued now, oldest first, without waiting (maybe none)."""
        ...

    async def recv(self, timeout: float | None = None) -> T_co:
        """The next item within ``timeout`` seconds (TimeoutError); EOFError once closed."""
        ...

    async def close(self) -> None:
        """Stop receiving (idempotent)."""
        ...


@runtime_checkable
class LivelinessWatch(Protocol):
    """A stream of liveliness appear/disappear events."""

    key_expr: str

    def __aiter__(self) -> AsyncIterator[LivelinessEvent]:
        """Iterate until the watch or its transport is closed."""
        ...

    async def __anext__(self) -> LivelinessEvent:
        """The next event; raises StopAsyncIteration once closed and drained."""
        ...

    async def recv(self, timeout: float | None = None) -> LivelinessEvent:
        """The next event, waiting at most ``timeout`` seconds (TimeoutError), or EOFError."""
        ...

    async def close(self) -> None:
        """Stop watching (idempotent)."""
        ...


@runtime_checkable
class Token(Protocol):
    """A declared liveliness token."""

    key: str

    async def undeclare(self) -> None:
        """Withdraw the token (idempotent); watchers see it disappear."""
        ...


@runtime_checkable
class BusReader(Protocol):
    """The bus as a watcher sees it: it can subscribe and watch, and has no way to publish.

    Monitors, the Foxglove bridge and recorders are typed against this, so that they are
    read-only by construction (mypy rejects a publish); a `Transport` is a `BusReader`.
    """

    def subscribe(
        self, key_expr: str, *, expected: type | None = None, maxsize: int = 256
    ) -> Subscription:
        """Subscribe; decoded messages (see `Transport.subscribe`)."""
        ...

    def subscribe_raw(self, key_expr: str, *, maxsize: int = 256,
                      batch_s: float | None = None) -> RawSubscription:
        """Subscribe to the payloads as sent, undecoded."""
        ...

    def watch_liveliness(
        self, key_expr: str, *, history: bool = True, maxsize: int = 1024
    ) -> LivelinessWatch:
        """Watch tokens matching ``key_expr``."""
        ...


@dataclass(frozen=True, slots=True)
class WireSample:
    """One sample exactly as zenoh carried it, with its attachment (the ROS 2 wire needs both)."""

    key: str
    """The concrete key it arrived on."""
    payload: bytes
    """The payload bytes as sent."""
    attachment: bytes | None
    """The sample's attachment bytes, None when it carried none."""


class WireQuery(Protocol):
    """A query received by a queryable (a ROS 2 service request): answer it once with `reply`."""

    key: str
    payload: bytes
    attachment: bytes | None

    def reply(self, payload: bytes, attachment: bytes | None = None) -> None:
        """Send the one reply, on the query's own key (any thread; later calls do nothing)."""
        ...


@runtime_checkable
class WirePublisher(Protocol):
    """A declared publisher of raw samples with attachments (`WireBus.declare_wire_publisher`)."""

    key: str

    def put(self, payload: bytes, attachment: bytes | None = None) -> None:
        """Send one sample (does not block the loop: zenoh queues it)."""
        ...

    def undeclare(self) -> None:
        """Withdraw the publisher (idempotent)."""
        ...


@runtime_checkable
class Transport(Protocol):
    """The bus as one process sees it."""

    async def publish(self, key: str, msg: Message) -> None:
        """Encode and publish one message on a concrete key."""
        ...

    async def publish_raw(self, key: str, payload: bytes) -> None:
        """Publish bytes as they are (for tools and for testing how peers treat bad payloads)."""
        ...

    def subscribe(
        self, key_expr: str, *, expected: type | None = None, maxsize: int = 256
    ) -> Subscription:
        """Subscribe; with ``expected``, payloads of any other schema arrive as `BadPayload`."""
        ...

    def subscribe_raw(self, key_expr: str, *, maxsize: int = 256,
                      batch_s: float | None = None) -> RawSubscription:
        """Subscribe to the payloads as sent, undecoded (recorders, bridges).

        ``batch_s``: hand what arrived to the consumer every ``batch_s`` seconds (and whenever
        it takes or waits) instead of waking the loop for each burst: for consumers that need
        no low latency, one wake-up a period costs far less CPU at sensor rates. Order, bounds
        and drop counting are the same.
        """
        ...

    async def wait_for_subscribers(self, key: str, timeout: float) -> bool:
        """Wait until some subscriber (any process) matches ``key``; False on timeout."""
        ...

    async def declare_token(self, key: str) -> Token:
        """Declare a liveliness token on a concrete key."""
        ...

    def watch_liveliness(
        self, key_expr: str, *, history: bool = True, maxsize: int = 1024
    ) -> LivelinessWatch:
        """Watch tokens matching ``key_expr``; ``history`` reports those already alive first."""
        ...

    async def close(self) -> None:
        """Close everything this transport opened (idempotent, quick)."""
        ...

    async def __aenter__(self) -> Transport:
        """Return the transport itself."""
        ...

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        """Close the transport."""
        ...


@runtime_checkable
class WireBus(Transport, Protocol):
    """The zenoh features beyond `Transport` that a foreign wire format needs (bus.ros2).

    Attachments on every sample, a publisher that keeps its last samples for subscribers that
    join late (zenoh's advanced publisher: ROS 2's transient-local durability), queryables and
    queries (ROS 2 services). Only `bus.zenoh_transport.ZenohTransport` implements it; the
    in-memory transport does not pretend to.
    """

    @property
    def zid(self) -> str:
        """This session's zenoh id, as hex (what ROS 2 liveliness tokens carry)."""
        ...

    def declare_wire_publisher(self, key: str, *, cache: int = 0) -> WirePublisher:
        """A publisher on a concrete key; ``cache`` > 0 keeps that many samples for late joiners."""
        ...

    def subscribe_wire(self, key_expr: str, *, history: bool = False,
                       maxsize: int = 256) -> ItemSubscription[WireSample]:
        """Every sample on ``key_expr`` with its attachment; ``history`` asks cached ones first."""
        ...

    def declare_queryable(self, key: str, *, maxsize: int = 64) -> ItemSubscription[WireQuery]:
        """Queries arriving on ``key`` (concrete), for the loop to answer."""
        ...

    async def query(self, key: str, payload: bytes, attachment: bytes | None = None,
                    timeout: float = 5.0) -> list[WireSample]:
        """Send one query and gather its replies within ``timeout`` seconds (maybe none)."""
        ...

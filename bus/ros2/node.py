"""A ROS 2 node on our zenoh bus: publishers, subscriptions, service clients and servers.

Everything rmw_zenoh does on the wire for these entities, over a `bus.protocols.WireBus`:
typed, hashed keys (`bus.ros2.wire`), CDR payloads (`bus.ros2.cdr`), the 33-byte attachment
on every sample, a liveliness token for the node and for each entity (so ``ros2 node list``,
``ros2 topic list`` and rmw_zenoh's own graph cache see them), and transient-local
publishers that keep their last samples for subscribers that join late.

A subscription never raises on what arrives: a sample of another type on the topic, one
without its attachment and one whose CDR does not decode are each dropped with one log line
(the first of each kind per subscription, then a count every 100), and the stream carries on.
"""

from __future__ import annotations

import contextlib
import itertools
import os
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from bus.errors import BadInputError
from bus.protocols import ItemSubscription, Token, WireBus, WirePublisher, WireQuery, WireSample
from bus.ros2.cdr import CdrError, Interfaces, interfaces
from bus.ros2.wire import (
    DEFAULT_QOS,
    GID_SIZE,
    Attachment,
    EntityKind,
    KeyStyle,
    Qos,
    check_domain,
    check_name,
    data_key,
    dds_type,
    domain_from_env,
    encode_attachment,
    entity_token,
    node_token,
    ros_type_of,
)

Log = Callable[[str], None]


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


@dataclass(frozen=True, slots=True)
class Ros2Message:
    """A received message: its topic, the message as nested dicts, how it came."""

    topic: str
    message: dict[str, Any]
    """The decoded message (`bus.ros2.cdr.Interfaces.decode`)."""
    attachment: Attachment | None
    """Sequence number, source time and sender GID (None on bridge-style keys)."""
    cdr: bytes
    """The payload as received (what a recorder writes)."""


class _Entity:
    def __init__(self, node: Ros2Node, topic: str, ros_type: str, kind: EntityKind,
                 qos: Qos, type_hash: str | None = None) -> None:
        self.node = node
        self.topic = check_name("name", topic)
        self.ros_type = ros_type
        self.type_hash = type_hash or node.types.type_hash(ros_type)
        self.kind = kind
        self.qos = qos
        self.entity_id = node.next_entity_id()
        self.gid = os.urandom(GID_SIZE)
        self.key = data_key(node.domain, self.topic, ros_type, self.type_hash, node.style)
        self._token: Token | None = None

    async def _announce(self) -> None:
        if self.node.style is KeyStyle.RMW_ZENOH:
            self._token = await self.node.bus.declare_token(self.token_key)

    @property
    def token_key(self) -> str:
        """This entity's liveliness token."""
        n = self.node
        return entity_token(n.domain, n.bus.zid, n.node_id, self.entity_id, self.kind,
                            n.namespace, n.name, self.topic, self.ros_type, self.type_hash,
                            self.qos)

    async def _withdraw(self) -> None:
        token, self._token = self._token, None
        if token is not None:
            await token.undeclare()


class Ros2Publisher(_Entity):
    """Publishes one topic's messages, each with its attachment."""

    def __init__(self, node: Ros2Node, topic: str, ros_type: str, qos: Qos) -> None:
        super().__init__(node, topic, ros_type, EntityKind.PUBLISHER, qos)
        self._pub: WirePublisher = node.bus.declare_wire_publisher(
            self.key, cache=qos.depth if qos.transient_local else 0)
        self._seq = itertools.count(1)
        self.published = 0

    def publish(self, message: Mapping[str, Any]) -> bytes:
        """Encode and send one message (nested dicts); returns the CDR bytes sent."""
        cdr = self.node.types.encode(self.ros_type, message)
        self.publish_cdr(cdr)
        return cdr

    def publish_cdr(self, cdr: bytes) -> None:
        """Send one message already encoded as CDR of this topic's type."""
        att = None
        if self.node.style is KeyStyle.RMW_ZENOH:
            att = encode_attachment(next(self._seq), self.node.clock_ns(), self.gid)
        self._pub.put(cdr, att)
        self.published += 1

    async def close(self) -> None:
        """Withdraw the publisher and its token."""
        self._pub.undeclare()
        await self._withdraw()


class Ros2Subscription(_Entity):
    """Receives one topic's messages of one type; drops (and says) what is not one."""

    def __init__(self, node: Ros2Node, topic: str, ros_type: str, qos: Qos,
                 maxsize: int, type_hash: str | None = None) -> None:
        super().__init__(node, topic, ros_type, EntityKind.SUBSCRIPTION, qos, type_hash)
        # Every type's key on this topic, so a wrong type is seen (and said) not ignored.
        expr = self.key if node.style is KeyStyle.BRIDGE else self.key.rsplit("/", 2)[0] + "/*/*"
        self._stream: ItemSubscription[WireSample] = node.bus.subscribe_wire(
            expr, history=qos.transient_local, maxsize=maxsize)
        self.dropped_bad = 0
        self._said: dict[str, int] = {}

    def _drop(self, kind: str, line: str) -> None:
        self.dropped_bad += 1
        n = self._said.get(kind, 0) + 1
        self._said[kind] = n
        if n == 1 or n % 100 == 0:
            more = f" ({n} so far)" if n > 1 else ""
            self.node.log(f"ros2: {self.topic}: dropped a sample: {line}{more}")

    def _accept(self, sample: WireSample) -> Ros2Message | None:
        att: Attachment | None = None
        if self.node.style is KeyStyle.RMW_ZENOH:
            if sample.key != self.key:
                parts = sample.key.split("/")
                try:
                    got = ros_type_of(parts[-2])
                except (BadInputError, IndexError):
                    got = sample.key
                if got == self.ros_type:
                    self._drop("hash", f"type hash {parts[-1]} is not {self.type_hash}")
                else:
                    self._drop("type", f"type {got}, not {self.ros_type}")
                return None
            try:
                att = Attachment.decode(sample.attachment)
            except BadInputError as exc:
                self._drop("attachment", str(exc))
                return None
        try:
            msg = self.node.types.decode(self.ros_type, sample.payload)
        except CdrError as exc:
            self._drop("cdr", str(exc))
            return None
        return Ros2Message(self.topic, msg, att, sample.payload)

    def take_ready(self) -> list[Ros2Message]:
        """Every good message queued now, oldest first, without waiting."""
        return [m for s in self._stream.take_ready() if (m := self._accept(s)) is not None]

    async def recv(self, timeout: float | None = None) -> Ros2Message:
        """The next good message within ``timeout`` seconds (TimeoutError); EOFError once closed."""
        loop_deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            left = None if loop_deadline is None else max(0.0, loop_deadline - time.monotonic())
            msg = self._accept(await self._stream.recv(left))
            if msg is not None:
                return msg

    def __aiter__(self) -> Ros2Subscription:
        return self

    async def __anext__(self) -> Ros2Message:
        try:
            return await self.recv()
        except EOFError:
            raise StopAsyncIteration from None

    async def close(self) -> None:
        """Stop receiving and withdraw the token."""
        await self._stream.close()
        await self._withdraw()


class Ros2ServiceClient(_Entity):
    """Calls one service: a zenoh query carrying the request and the client's attachment."""

    def __init__(self, node: Ros2Node, name: str, srv_type: str,
                 type_hash: str | None = None) -> None:
        # type_hash: a server announcing another definition's hash
        super().__init__(node, name, srv_type, EntityKind.CLIENT, DEFAULT_QOS, type_hash)
        self._seq = itertools.count(1)

    async def call(self, request: Mapping[str, Any], timeout: float = 5.0) -> dict[str, Any]:
        """Send a request and wait for the response (TimeoutError when none comes)."""
        cdr = self.node.types.encode(f"{self.ros_type}_Request", request)
        seq = next(self._seq)
        att = Attachment(seq, self.node.clock_ns(), self.gid).encode()
        replies = await self.node.bus.query(self.key, cdr, att, timeout)
        for reply in replies:
            try:
                echoed = Attachment.decode(reply.attachment)
            except BadInputError:
                echoed = None
            if echoed is not None and echoed.sequence != seq:
                continue
            return self.node.types.decode(f"{self.ros_type}_Response", reply.payload)
        raise TimeoutError(f"no reply from {self.topic} ({self.ros_type}) in {timeout:g} s")


@dataclass(frozen=True, slots=True)
class ServiceRequest:
    """A request a service server took: answer it with `Ros2ServiceServer.respond`."""

    request: dict[str, Any]
    query: WireQuery
    attachment: Attachment | None


class Ros2ServiceServer(_Entity):
    """Serves one service: a queryable; replies echo the request's sequence number and GID."""

    def __init__(self, node: Ros2Node, name: str, srv_type: str) -> None:
        super().__init__(node, name, srv_type, EntityKind.SERVICE, DEFAULT_QOS)
        self._queries: ItemSubscription[WireQuery] = node.bus.declare_queryable(self.key)

    async def take(self, timeout: float | None = None) -> ServiceRequest:
        """The next well-formed request (bad ones are answered with nothing and said)."""
        while True:
            query = await self._queries.recv(timeout)
            try:
                att = Attachment.decode(query.attachment)
                req = self.node.types.decode(f"{self.ros_type}_Request", query.payload)
            except BadInputError as exc:
                self.node.log(f"ros2: {self.topic}: dropped a request: {exc}")
                query.reply(b"")
                continue
            return ServiceRequest(req, query, att)

    def respond(self, request: ServiceRequest, response: Mapping[str, Any]) -> None:
        """Reply to one request."""
        cdr = self.node.types.encode(f"{self.ros_type}_Response", response)
        att = request.attachment
        echo = Attachment(att.sequence if att else 0, self.node.clock_ns(),
                          att.gid if att else self.gid).encode()
        request.query.reply(cdr, echo)

    async def close(self) -> None:
        """Stop serving and withdraw the token."""
        await self._queries.close()
        await self._withdraw()


class Ros2Node:
    """One ROS 2 node on a `WireBus`; entities made through it are closed with it."""

    _ids = itertools.count(0)

    def __init__(self, bus: WireBus, name: str, *, namespace: str = "", domain: int = 0,
                 style: KeyStyle = KeyStyle.RMW_ZENOH, types: Interfaces | None = None,
                 clock_ns: Callable[[], int] = time.time_ns, log: Log = _stderr) -> None:
        self.bus = bus
        self.name = check_name("node name", name).lstrip("/")
        self.namespace = check_name("namespace", namespace) if namespace.strip("/") else ""
        self.domain = check_domain(domain)
        self.style = style
        self.types = types or interfaces()
        self.clock_ns = clock_ns
        self.log = log
        self.node_id = next(Ros2Node._ids)
        self._entity_ids = itertools.count(self.node_id * 1000 + 1)
        self._entities: list[Any] = []
        self._token: Token | None = None

    def next_entity_id(self) -> int:
        """A fresh entity id within this node."""
        return next(self._entity_ids)

    @property
    def token_key(self) -> str:
        """The node's liveliness token."""
        return node_token(self.domain, self.bus.zid, self.node_id, self.namespace, self.name)

    async def start(self) -> Ros2Node:
        """Announce the node (its liveliness token)."""
        if self.style is KeyStyle.RMW_ZENOH and self._token is None:
            self._token = await self.bus.declare_token(self.token_key)
        return self

    async def _add(self, entity: Any) -> Any:
        await entity._announce()
        self._entities.append(entity)
        return entity

    async def publisher(self, topic: str, ros_type: str, qos: Qos = DEFAULT_QOS) -> Ros2Publisher:
        """A publisher (announced before it returns)."""
        pub: Ros2Publisher = await self._add(Ros2Publisher(self, topic, ros_type, qos))
        return pub

    async def subscription(self, topic: str, ros_type: str, qos: Qos = DEFAULT_QOS,
                           maxsize: int = 64, type_hash: str | None = None
                           ) -> Ros2Subscription:
        """A subscription (announced before it returns).

        ``type_hash`` overrides the computed one (a publisher announcing its own definition's).
        """
        sub: Ros2Subscription = await self._add(
            Ros2Subscription(self, topic, ros_type, qos, maxsize, type_hash))
        return sub

    async def client(self, name: str, srv_type: str,
                     type_hash: str | None = None) -> Ros2ServiceClient:
        """A service client; ``type_hash`` overrides the computed one (the server's own)."""
        cli: Ros2ServiceClient = await self._add(
            Ros2ServiceClient(self, name, srv_type, type_hash))
        return cli

    async def server(self, name: str, srv_type: str) -> Ros2ServiceServer:
        """A service server."""
        srv: Ros2ServiceServer = await self._add(Ros2ServiceServer(self, name, srv_type))
        return srv

    async def close(self) -> None:
        """Close every entity and withdraw the node's token (idempotent)."""
        entities, self._entities = self._entities, []
        for entity in reversed(entities):
            with contextlib.suppress(RuntimeError):
                if hasattr(entity, "close"):
                    await entity.close()
                else:
                    await entity._withdraw()
        token, self._token = self._token, None
        if token is not None:
            with contextlib.suppress(RuntimeError):
                await token.undeclare()

    async def __aenter__(self) -> Ros2Node:
        return await self.start()

    async def __aexit__(self, *exc: object) -> None:
        await self.close()


__all__ = ["Ros2Message", "Ros2Node", "Ros2Publisher", "Ros2ServiceClient",
           "Ros2ServiceServer", "Ros2Subscription", "ServiceRequest", "dds_type",
           "domain_from_env"]

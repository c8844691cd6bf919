"""rmw_zenoh's names and framing: topic keys, liveliness tokens, QoS strings, the attachment.

Pure functions and value types, no I/O (rmw_zenoh's ``docs/design.md`` and
``rmw_zenoh_cpp/src/detail/liveliness_utils.cpp`` describe the format):

* A topic's data key is ``<domain>/<topic>/<pkg>::msg::dds_::<Name>_/<RIHS01 hash>`` (the topic
  without its leading slash); a service's is the same with ``srv`` (``action`` for an action's
  own services and topics).
* Every sample carries a 33-byte attachment: the sequence number and the source timestamp in
  nanoseconds (int64, little endian), then the 16-byte publisher GID as a byte sequence (its
  length, 16, in one byte).
* Each node and each of its entities holds a liveliness token
  ``@ros2_lv/<domain>/<zid>/<node id>/<entity id>/<kind>/<enclave>/<namespace>/<node>[/<topic>/
  <type>/<hash>/<qos>]``, with ``/`` inside a name written ``%`` and an empty name as ``%``.

`KeyStyle.BRIDGE` is zenoh-bridge-ros2dds's mapping instead (the bare topic name, no type or
hash in the key, no attachment, no tokens), for a DDS-only robot behind that bridge.
"""

from __future__ import annotations

import enum
import os
import struct
from dataclasses import dataclass

from bus.errors import BadInputError

ATTACHMENT_SIZE = 33
"""Bytes of an rmw_zenoh attachment: int64 sequence, int64 timestamp, length byte, 16-byte GID."""

GID_SIZE = 16
"""Bytes of an entity's global id."""

_ATTACHMENT = struct.Struct("<qqB16s")

LIVELINESS_ROOT = "@ros2_lv"
"""First chunk of every rmw_zenoh liveliness token."""


class KeyStyle(enum.StrEnum):
    """How topics map onto zenoh keys."""

    RMW_ZENOH = "rmw_zenoh"
    """ROS 2's zenoh middleware: typed, hashed keys, attachments, liveliness tokens."""
    BRIDGE = "bridge"
    """zenoh-bridge-ros2dds: the bare topic name as the key, plain CDR payloads."""


class EntityKind(enum.StrEnum):
    """The entity kinds of rmw_zenoh's liveliness tokens."""

    NODE = "NN"
    PUBLISHER = "MP"
    SUBSCRIPTION = "MS"
    SERVICE = "SS"
    CLIENT = "SC"


class Durability(enum.IntEnum):
    """ROS 2 durability, as its code in a QoS string."""

    VOLATILE = 2
    TRANSIENT_LOCAL = 1


class Reliability(enum.IntEnum):
    """ROS 2 reliability, as its code in a QoS string."""

    RELIABLE = 1
    BEST_EFFORT = 2


@dataclass(frozen=True, slots=True)
class Qos:
    """The QoS of a publisher or subscription (keep-last history; what we use)."""

    depth: int = 10
    """History depth: the samples a subscription queues, the samples a transient-local
    publisher keeps for late joiners."""
    durability: Durability = Durability.VOLATILE
    reliability: Reliability = Reliability.RELIABLE

    @property
    def transient_local(self) -> bool:
        """True when late subscribers get the publisher's kept samples."""
        return self.durability is Durability.TRANSIENT_LOCAL

    def encode(self) -> str:
        """The QoS string of a liveliness token (defaults left empty, as rmw_zenoh writes it).

        ``<reliability>:<durability>:<history>,<depth>:<deadline>:<lifespan>:<liveliness>``;
        the defaults are reliable, volatile and keep-last, and an empty field means the default.
        """
        rel = "" if self.reliability is Reliability.RELIABLE else str(int(self.reliability))
        dur = "" if self.durability is Durability.VOLATILE else str(int(self.durability))
        return f"{rel}:{dur}:,{self.depth}:,:,:,,"

    @classmethod
    def decode(cls, text: str) -> Qos:
        """Parse a token's QoS string (`encode`'s form); BadInputError when it is not one.

        Fields this type does not hold (deadline, lifespan, liveliness) are read past.
        """
        parts = text.split(":")
        try:
            rel, dur, hist = parts[0], parts[1], parts[2]
            depth_text = hist.split(",")[1] if "," in hist else ""
            # Empty, or 0 (the system default), means the default.
            return cls(depth=int(depth_text) if depth_text else DEFAULT_QOS.depth,
                       durability=Durability(int(dur)) if dur not in ("", "0")
                       else Durability.VOLATILE,
                       reliability=Reliability(int(rel)) if rel not in ("", "0")
                       else Reliability.RELIABLE)
        except (IndexError, ValueError):
            raise BadInputError(f"bad ROS 2 QoS string {text!r}") from None


DEFAULT_QOS = Qos()
"""Reliable, volatile, keep last 10: ROS 2's default for topics and services."""

LATCHED_QOS = Qos(depth=1, durability=Durability.TRANSIENT_LOCAL)
"""Transient local, depth 1: what map servers and static transform broadcasters use."""

SENSOR_QOS = Qos(depth=5, reliability=Reliability.BEST_EFFORT)
"""ROS 2's sensor-data profile (best effort, depth 5)."""


@dataclass(frozen=True, slots=True)
class Attachment:
    """The per-sample attachment rmw_zenoh writes and its subscribers require."""

    sequence: int
    """The publisher's (or client's) sequence number, from 1."""
    timestamp_ns: int
    """Source timestamp, nanoseconds since the epoch."""
    gid: bytes
    """The sending entity's 16-byte global id."""

    def encode(self) -> bytes:
        """The 33 bytes on the wire."""
        return encode_attachment(self.sequence, self.timestamp_ns, self.gid)

    @classmethod
    def decode(cls, data: bytes | None) -> Attachment:
        """Parse an attachment; BadInputError naming what is wrong when it is not one."""
        if data is None:
            raise BadInputError("sample has no attachment (rmw_zenoh requires one)")
        if len(data) != ATTACHMENT_SIZE:
            raise BadInputError(f"attachment is {len(data)} bytes, not {ATTACHMENT_SIZE}")
        seq, stamp, n, gid = _ATTACHMENT.unpack(data)
        if n != GID_SIZE:
            raise BadInputError(f"attachment GID length is {n}, not {GID_SIZE}")
        return cls(sequence=seq, timestamp_ns=stamp, gid=gid)


def encode_attachment(sequence: int, timestamp_ns: int, gid: bytes) -> bytes:
    """`Attachment.encode` without making an `Attachment` (a publisher's hot path)."""
    return _ATTACHMENT.pack(sequence, timestamp_ns, GID_SIZE, gid)


def check_domain(domain: int) -> int:
    """Return ``domain`` if it is a usable ROS_DOMAIN_ID (0-232), else BadInputError."""
    if not 0 <= domain <= 232:
        raise BadInputError(f"bad ROS domain id {domain}: use 0 to 232")
    return domain


def domain_from_env(override: int | None = None) -> int:
    """``override`` if given, else ``ROS_DOMAIN_ID`` (0 when unset), checked."""
    if override is not None:
        return check_domain(override)
    text = os.environ.get("ROS_DOMAIN_ID", "").strip()
    if not text:
        return 0
    try:
        return check_domain(int(text))
    except ValueError:
        raise BadInputError(f"bad ROS_DOMAIN_ID {text!r}: want a number 0-232") from None


def check_name(what: str, name: str) -> str:
    """Return a ROS 2 topic/service/node name with its leading slash, else BadInputError."""
    bare = name.strip("/")
    if not bare or any(not part or not (part[0].isalpha() or part[0] == "_")
                       or not all(c.isalnum() or c == "_" for c in part)
                       for part in bare.split("/")):
        raise BadInputError(
            f"bad ROS 2 {what} {name!r}: parts of letters, digits and '_', not starting "
            "with a digit, separated by '/'")
    return "/" + bare


def dds_type(ros_type: str) -> str:
    """``geometry_msgs/msg/Twist`` -> ``geometry_msgs::msg::dds_::Twist_``."""
    parts = ros_type.split("/")
    if len(parts) != 3 or parts[1] not in ("msg", "srv", "action") or not all(parts):
        raise BadInputError(f"bad ROS 2 type {ros_type!r}: want <package>/<msg|srv|action>/<Name>")
    pkg, kind, name = parts
    return f"{pkg}::{kind}::dds_::{name}_"


def ros_type_of(dds: str) -> str:
    """``geometry_msgs::msg::dds_::Twist_`` -> ``geometry_msgs/msg/Twist`` (BadInputError)."""
    parts = dds.split("::")
    if len(parts) != 4 or parts[2] != "dds_" or not parts[3].endswith("_"):
        raise BadInputError(f"bad DDS type name {dds!r}")
    return f"{parts[0]}/{parts[1]}/{parts[3][:-1]}"


def data_key(domain: int, topic: str, ros_type: str, type_hash: str,
             style: KeyStyle = KeyStyle.RMW_ZENOH) -> str:
    """The zenoh key a topic's (or service's) samples travel on."""
    bare = check_name("topic", topic).lstrip("/")
    if style is KeyStyle.BRIDGE:
        return bare
    return f"{check_domain(domain)}/{bare}/{dds_type(ros_type)}/{type_hash}"


@dataclass(frozen=True, slots=True)
class DataKey:
    """What an rmw_zenoh data key names (`parse_data_key`)."""

    domain: int
    topic: str
    """The topic (or service) with its leading slash."""
    ros_type: str
    """``pkg/msg/Name`` (``srv`` or ``action`` for those)."""
    type_hash: str


def parse_data_key(key: str) -> DataKey | None:
    """The parts of an rmw_zenoh data key, or None when ``key`` is not one.

    The topic is every chunk between the domain and the DDS type name.
    """
    parts = key.split("/")
    if len(parts) < 4 or not parts[0].isdigit() or not parts[-1].startswith("RIHS01_"):
        return None
    try:
        ros_type = ros_type_of(parts[-2])
        topic = check_name("topic", "/".join(parts[1:-2]))
        domain = check_domain(int(parts[0]))
    except BadInputError:
        return None
    return DataKey(domain, topic, ros_type, parts[-1])


def mangle(name: str) -> str:
    """A name as a liveliness-token chunk: ``/`` written ``%``, empty as ``%``."""
    return name.replace("/", "%") if name else "%"


def node_token(domain: int, zid: str, node_id: int, namespace: str, node: str,
               enclave: str = "") -> str:
    """The liveliness token of a node."""
    return "/".join((LIVELINESS_ROOT, str(domain), zid, str(node_id), str(node_id),
                     EntityKind.NODE.value, mangle(enclave), mangle(namespace), node))


def entity_token(domain: int, zid: str, node_id: int, entity_id: int, kind: EntityKind,
                 namespace: str, node: str, topic: str, ros_type: str, type_hash: str,
                 qos: Qos, enclave: str = "") -> str:
    """The liveliness token of a publisher, subscription, service or client."""
    return "/".join((LIVELINESS_ROOT, str(domain), zid, str(node_id), str(entity_id),
                     kind.value, mangle(enclave), mangle(namespace), node,
                     mangle(check_name("topic", topic)), dds_type(ros_type), type_hash,
                     qos.encode()))


@dataclass(frozen=True, slots=True)
class EntityToken:
    """What an entity's liveliness token says (`parse_entity_token`)."""

    domain: int
    zid: str
    kind: EntityKind
    namespace: str
    """The node's namespace ("" for the root)."""
    node: str
    topic: str
    """The topic or service name, with its leading slash."""
    ros_type: str
    """``pkg/msg/Name`` (``srv`` or ``action`` for those)."""
    type_hash: str
    """The ``RIHS01_...`` hash the entity announces (its own definition's)."""
    qos: Qos


def parse_entity_token(key: str) -> EntityToken | None:
    """The fields of a publisher, subscription, service or client token; None for anything else.

    Node tokens, other roots and malformed keys give None (a watcher skips them).
    """
    parts = key.split("/")
    if len(parts) != 13 or parts[0] != LIVELINESS_ROOT:
        return None
    try:
        kind = EntityKind(parts[5])
        if kind is EntityKind.NODE:
            return None
        return EntityToken(
            domain=check_domain(int(parts[1])), zid=parts[2], kind=kind,
            namespace="" if parts[7] == "%" else parts[7].replace("%", "/"), node=parts[8],
            topic=check_name("topic", parts[9].replace("%", "/")),
            ros_type=ros_type_of(parts[10]), type_hash=parts[11], qos=Qos.decode(parts[12]))
    except (BadInputError, ValueError):
        return None

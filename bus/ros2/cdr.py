"""CDR (de)serialisation and RIHS01 type hashes of ROS 2 messages: the only rosbags importer.

`Interfaces` is a type store: ROS 2 Jazzy's standard messages (rosbags' store) plus the
interface files shipped in ``bus/ros2/interfaces/<package>/{msg,srv,action}/`` (our own
``krr_assistant_msgs``, Nav2's NavigateToPose, action_msgs' CancelGoal). Messages cross this
module as plain nested dicts (sequences of numbers as numpy arrays), so no other module sees
rosbags' classes.

Type hashes are computed here from the type description of REP 2011 rather than by rosbags'
``hash_rihs01``, for two reasons: services and actions (their hash describes request, response
and event message together) are not messages to rosbags, and ROS 2's ``.msg`` ``char`` is a
``uint8`` in the type description, which rosbags hashes as a char. The known-answer tests
(tests/unit/bus/test_ros2_cdr.py) hold official hashes of a message, a service and an action's
services.
"""

from __future__ import annotations

import functools
import hashlib
import json
import struct
from collections.abc import Callable, Iterator, Mapping
from dataclasses import fields as dc_fields
from dataclasses import is_dataclass
from functools import cache
from pathlib import Path
from typing import Any

from rosbags.interfaces import (
    Nodetype,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.interfaces import Qos as BagQos
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from bus.errors import BadInputError
from bus.ros2.wire import Durability, Qos, Reliability

INTERFACES_DIR = Path(__file__).with_name("interfaces")
"""Where the shipped interface packages live (one folder per ROS 2 package)."""

CDR_HEADER = b"\x00\x01\x00\x00"
"""The encapsulation header of little-endian plain CDR, the first 4 bytes of every payload."""

_TYPE_IDS = {"int8": 2, "uint8": 3, "int16": 4, "uint16": 5, "int32": 6, "uint32": 7,
             "int64": 8, "uint64": 9, "float32": 10, "float64": 11, "float128": 12,
             "char": 3, "bool": 15, "byte": 16, "string": 17}
"""REP 2011's FieldType ids; ``char`` is uint8 in ROS 2's IDL, and so in its hashes."""
_BOUNDED_STRING = 21
_NESTED = 1
_ARRAY, _BOUNDED_SEQ, _SEQ = 48, 96, 144


class CdrError(BadInputError):
    """A payload that is not a CDR message of the type expected, or an unknown type."""


def _norm(name: str) -> str:
    """Rosbags writes ``pkg/srv/msg/X``-style names for srv and action parts: undo it."""
    return name.replace("/srv/msg/", "/srv/").replace("/action/msg/", "/action/")


def _norm_desc(desc: Any) -> Any:
    kind, rest = desc
    if kind == Nodetype.NAME:
        return kind, _norm(rest)
    if kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
        sub, count = rest
        return kind, (_norm_desc(sub), count)
    return desc


def _split_sections(text: str, n: int, path: str) -> list[str]:
    sections: list[list[str]] = [[]]
    for line in text.splitlines():
        if line.strip() == "---":
            sections.append([])
        else:
            sections[-1].append(line)
    if len(sections) != n:
        raise CdrError(f"{path}: {len(sections)} sections separated by '---', not {n}")
    return ["\n".join(s) for s in sections]


class Interfaces:
    """The ROS 2 types we speak: encode, decode, hash, and describe each one."""

    def __init__(self, extra_dirs: tuple[Path, ...] = ()) -> None:
        self._store = get_typestore(Stores.ROS2_JAZZY)
        self._builders: dict[str, Callable[[Any], Any]] = {}
        defs: dict[str, Any] = {}
        for root in (INTERFACES_DIR, *extra_dirs):
            for path in sorted(root.glob("*/*/*")):
                self._read_interface(path, defs)
        self._store.register(defs)

    # --- loading ---------------------------------------------------------------------------

    def _add(self, text: str, name: str, defs: dict[str, Any]) -> None:
        for key, (consts, fields) in get_types_from_msg(text, name).items():
            defs[_norm(key)] = (consts, [(f, _norm_desc(d)) for f, d in fields])

    def _add_service(self, base: str, request: str, response: str,
                     defs: dict[str, Any]) -> None:
        self._add(request, f"{base}_Request", defs)
        self._add(response, f"{base}_Response", defs)
        self._add(f"service_msgs/msg/ServiceEventInfo info\n{base}_Request[<=1] request\n"
                  f"{base}_Response[<=1] response", f"{base}_Event", defs)
        # The service as REP 2011 describes it: what its hash is computed over.
        self._add(f"{base}_Request request_message\n{base}_Response response_message\n"
                  f"{base}_Event event_message", base, defs)

    def _read_interface(self, path: Path, defs: dict[str, Any]) -> None:
        pkg, kind, name = path.parts[-3], path.parts[-2], path.stem
        text = path.read_text(encoding="utf-8")
        base = f"{pkg}/{kind}/{name}"
        if kind == "msg" and path.suffix == ".msg":
            self._add(text, base, defs)
        elif kind == "srv" and path.suffix == ".srv":
            request, response = _split_sections(text, 2, str(path))
            self._add_service(base, request, response, defs)
        elif kind == "action" and path.suffix == ".action":
            goal, result, feedback = _split_sections(text, 3, str(path))
            self._add(goal, f"{base}_Goal", defs)
            self._add(result, f"{base}_Result", defs)
            self._add(feedback, f"{base}_Feedback", defs)
            uuid = "unique_identifier_msgs/msg/UUID goal_id"
            self._add_service(f"{base}_SendGoal", f"{uuid}\n{base}_Goal goal",
                              "bool accepted\nbuiltin_interfaces/msg/Time stamp", defs)
            self._add_service(f"{base}_GetResult", uuid, f"int8 status\n{base}_Result result",
                              defs)
            self._add(f"{uuid}\n{base}_Feedback feedback", f"{base}_FeedbackMessage", defs)

    # --- what callers use ------------------------------------------------------------------

    def knows(self, ros_type: str) -> bool:
        """True when ``ros_type`` (``pkg/msg/Name``) is a type of this store."""
        return ros_type in self._store.fielddefs

    def _check(self, ros_type: str) -> None:
        if ros_type not in self._store.fielddefs:
            raise CdrError(f"unknown ROS 2 type {ros_type!r}")

    def type_hash(self, ros_type: str) -> str:
        """The RIHS01 hash of a message, service or action part (``RIHS01_<sha256 hex>``)."""
        self._check(ros_type)
        return _rihs01(self._store.fielddefs, ros_type)

    def msgdef(self, ros_type: str) -> str:
        """The message definition text with its dependencies (rosbag2's ``ros2msg`` schema)."""
        self._check(ros_type)
        if "/msg/" not in ros_type:  # rosbags writes definitions of topic messages only
            raise CdrError(f"no message definition text for {ros_type} (not a pkg/msg type)")
        text, _digest = self._store.generate_msgdef(ros_type, ros_version=2)
        return text

    def buffer(self, ros_type: str, message: Mapping[str, Any] | None = None) -> MessageBuffer:
        """A `MessageBuffer` of ``ros_type`` holding ``message`` (missing fields zero)."""
        self._check(ros_type)
        return MessageBuffer(self, ros_type, message)

    def encode(self, ros_type: str, message: Mapping[str, Any]) -> bytes:
        """CDR bytes (with the little-endian header) of a message given as nested dicts.

        Missing fields take their type's zero value; an unknown field is a CdrError.
        """
        build = self._builder(ros_type)
        try:
            return bytes(self._store.serialize_cdr(build(message), ros_type))
        except CdrError:
            raise
        except (TypeError, ValueError, KeyError, AttributeError, OverflowError) as exc:
            raise CdrError(f"cannot encode {ros_type}: {exc}") from None

    def decode(self, ros_type: str, data: bytes) -> dict[str, Any]:
        """A CDR payload as nested dicts; CdrError with one line when it is not one."""
        self._check(ros_type)
        if len(data) < 4 or data[:2] != CDR_HEADER[:2]:
            raise CdrError(f"not little-endian CDR for {ros_type}: header {data[:4].hex()}")
        try:
            obj = self._store.deserialize_cdr(data, ros_type)
        except Exception as exc:  # rosbags raises assorted errors on bad bytes
            detail = " ".join(str(exc).split()) or type(exc).__name__
            raise CdrError(f"bad CDR for {ros_type} ({len(data)} bytes): {detail}") from None
        decoded: dict[str, Any] = _as_dict(obj)
        return decoded

    def _builder(self, ros_type: str) -> Callable[[Any], Any]:
        build = self._builders.get(ros_type)
        if build is None:
            self._check(ros_type)
            build = self._make_builder(ros_type)
            self._builders[ros_type] = build
        return build

    def _make_builder(self, ros_type: str) -> Callable[[Any], Any]:
        cls = self._store.types[ros_type]
        _consts, fields = self._store.fielddefs[ros_type]
        plan = [(name, self._field_builder(desc)) for name, desc in fields]
        names = {name for name, _ in plan}

        def build(value: Any) -> Any:
            if not isinstance(value, Mapping):
                raise CdrError(f"{ros_type}: want a mapping of fields, not {type(value).__name__}")
            unknown = set(value) - names
            if unknown:
                raise CdrError(f"{ros_type} has no field {sorted(unknown)[0]!r}")
            return cls(**{name: make(value.get(name)) for name, make in plan})

        return build

    def _field_builder(self, desc: Any) -> Callable[[Any], Any]:
        import numpy as np  # rosbags' sequences of numbers are numpy arrays

        kind, rest = desc
        if kind == Nodetype.NAME:
            sub = rest
            return lambda v: self._builder(sub)({} if v is None else v)
        if kind == Nodetype.BASE:
            base = rest[0]
            if base == "string":
                return lambda v: "" if v is None else str(v)
            if base == "bool":
                return lambda v: bool(v)
            if base in ("float32", "float64"):
                return lambda v: 0.0 if v is None else float(v)
            return lambda v: 0 if v is None else int(v)
        (sub_kind, sub_rest), count = rest
        if sub_kind == Nodetype.BASE and sub_rest[0] not in ("string", "bool"):
            dtype = _NUMPY_DTYPES[sub_rest[0]]
            size = count if kind == Nodetype.ARRAY else None

            def numbers(v: Any) -> Any:
                arr = np.zeros(size or 0, dtype=dtype) if v is None else np.asarray(v, dtype)
                if size is not None and arr.shape != (size,):
                    raise CdrError(f"a fixed array of {size} values got {arr.shape}")
                return arr

            return numbers
        item = self._field_builder((sub_kind, sub_rest))
        return lambda v: [item(x) for x in (v or ())]


class MessageBuffer:
    """One message built once and encoded again and again with some of its values changed.

    For a publisher's hot path (odometry, transforms, scans, the clock at the control rate):
    building a message from nested dicts (`Interfaces.encode`) costs about as much as
    serialising it, so a buffer keeps the built message and changes only the values a caller
    sets through setters made once per field path (`setter`). A setter of a number field
    stores the value as given (`encode` raises CdrError when it does not fit the field); the
    others coerce their value as `Interfaces.encode` does (strings, numpy arrays of the
    field's dtype, nested messages from dicts).
    """

    def __init__(self, types: Interfaces, ros_type: str,
                 message: Mapping[str, Any] | None = None) -> None:
        self._types = types
        self.ros_type = ros_type
        self._message = types._builder(ros_type)(message or {})
        self._msgdef = types._store.get_msgdef(ros_type)
        self._out: memoryview | None = None

    def setter(self, *path: str | int) -> Callable[[Any], None]:
        """A function setting the value at ``path`` (field names; list indices as ints).

        Raises:
            CdrError: ``path`` names no field of the message (or indexes past a list).
        """
        if not path or not isinstance(path[-1], str):
            raise CdrError(f"{self.ros_type}: a setter's path ends with a field name, not "
                           f"{path!r}")
        fielddefs = self._types._store.fielddefs
        obj: Any = self._message
        desc: Any = (Nodetype.NAME, self.ros_type)

        for step in path[:-1]:
            if isinstance(step, int):
                if desc[0] not in (Nodetype.ARRAY, Nodetype.SEQUENCE):
                    raise CdrError(f"{self.ros_type}: {path!r} indexes a field that is no list")
                try:
                    obj = obj[step]
                except IndexError:
                    raise CdrError(f"{self.ros_type}: {path!r}: no item {step}") from None
                desc = desc[1][0]
            else:
                desc = self._field(fielddefs, desc, step, path)
                obj = getattr(obj, step)
        name = path[-1]
        leaf = self._field(fielddefs, desc, name, path)
        if leaf[0] == Nodetype.BASE and leaf[1][0] in _NUMPY_DTYPES:
            # A number is stored as given (the hot path); encode says when one does not fit.
            return functools.partial(setattr, obj, name)
        make = self._types._field_builder(leaf)
        target = obj

        def set_value(value: Any) -> None:
            setattr(target, name, make(value))

        return set_value

    def _field(self, fielddefs: Mapping[str, Any], desc: Any, name: str,
               path: tuple[str | int, ...]) -> Any:
        if desc[0] != Nodetype.NAME:
            raise CdrError(f"{self.ros_type}: {path!r} goes inside a field that is no message")
        fields = dict(fielddefs[desc[1]][1])
        if name not in fields:
            raise CdrError(f"{desc[1]} has no field {name!r} (in {path!r})")
        return fields[name]

    def encode(self) -> bytes:
        """The message's CDR bytes as it is now (with the little-endian header).

        The bytes are written into the previous encode's buffer while the message keeps its
        size (strings and sequences of the same lengths), which spares the sizing pass; a
        message that outgrew it, or shrank, is sized and written afresh.
        """
        store, msgdef, out = self._types._store, self._msgdef, self._out
        if out is not None:
            try:
                end = msgdef.serialize_cdr_le(out[4:], 0, self._message, store) + 4
            except (struct.error, ValueError, IndexError):
                end = -1
            if end == len(out):
                return bytes(out)
        try:
            out = memoryview(bytearray(4 + msgdef.getsize_cdr(0, self._message, store)))
            out[:4] = CDR_HEADER
            msgdef.serialize_cdr_le(out[4:], 0, self._message, store)
        except (TypeError, ValueError, AttributeError, OverflowError, struct.error) as exc:
            raise CdrError(f"cannot encode {self.ros_type}: {exc}") from None
        self._out = out
        return bytes(out)


_NUMPY_DTYPES = {"int8": "int8", "uint8": "uint8", "char": "uint8", "byte": "uint8",
                 "int16": "int16", "uint16": "uint16", "int32": "int32", "uint32": "uint32",
                 "int64": "int64", "uint64": "uint64", "float32": "float32",
                 "float64": "float64"}


def _as_dict(obj: Any) -> Any:
    if is_dataclass(obj) and not isinstance(obj, type):
        # Constants are dataclass fields to rosbags; ROS 2 field names are never upper case.
        return {f.name: _as_dict(getattr(obj, f.name)) for f in dc_fields(obj)
                if not f.name.startswith("__") and not f.name.isupper()}
    if isinstance(obj, list):
        return [_as_dict(x) for x in obj]
    return obj


def _rihs01(fielddefs: Mapping[str, Any], top: str) -> str:
    """REP 2011's hash: sha256 of the JSON type description of ``top`` and what it refers to."""
    described: dict[str, dict[str, Any]] = {}

    def field(name: str, desc: Any) -> dict[str, Any]:
        offset = capacity = string_capacity = 0
        nested = ""
        kind, rest = desc
        if kind == Nodetype.ARRAY:
            (kind, rest), capacity = rest
            offset = _ARRAY
        elif kind == Nodetype.SEQUENCE:
            (kind, rest), capacity = rest
            offset = _BOUNDED_SEQ if capacity else _SEQ
        if kind == Nodetype.NAME:
            type_id = offset + _NESTED
            nested = rest
            describe(nested)
        elif rest[0] == "string" and rest[1]:
            type_id = offset + _BOUNDED_STRING
            string_capacity = rest[1]
        else:
            type_id = offset + _TYPE_IDS[rest[0]]
        return {"name": name, "type": {"type_id": type_id, "capacity": capacity,
                                       "string_capacity": string_capacity,
                                       "nested_type_name": nested}}

    def describe(name: str) -> dict[str, Any]:
        if name not in described:
            described[name] = {}  # placeholder: a type never refers to itself, but be safe
            fields = fielddefs[name][1] or [("structure_needs_at_least_one_member",
                                             (Nodetype.BASE, ("uint8", 0)))]
            described[name] = {"type_name": name,
                               "fields": [field(f, d) for f, d in fields]}
        return described[name]

    root = describe(top)
    refs = [described[k] for k in sorted(described) if k != top]
    text = json.dumps({"type_description": root, "referenced_type_descriptions": refs})
    return "RIHS01_" + hashlib.sha256(text.encode()).hexdigest()


@cache
def interfaces() -> Interfaces:
    """The process's one type store (built once: parsing the interfaces takes ~0.1 s)."""
    return Interfaces()


_INFINITE = QosTime(9223372036, 854775807)
"""ROS 2's "no deadline / no lifespan / no lease" duration, as ``ros2 bag record`` writes it."""


def _bag_qos(qos: Qos) -> BagQos:
    return BagQos(
        history=QosHistory.KEEP_LAST, depth=qos.depth,
        reliability=(QosReliability.BEST_EFFORT if qos.reliability is Reliability.BEST_EFFORT
                     else QosReliability.RELIABLE),
        durability=(QosDurability.TRANSIENT_LOCAL
                    if qos.durability is Durability.TRANSIENT_LOCAL else QosDurability.VOLATILE),
        deadline=_INFINITE, lifespan=_INFINITE, liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=_INFINITE, avoid_ros_namespace_conventions=False)


class BagWriter:
    """A rosbag2 (MCAP storage, ``ros2msg`` schemas, CDR messages) that ``ros2 bag play`` opens.

    Messages are written as the CDR bytes that crossed the wire, never re-encoded. Each topic's
    offered QoS (when its first message is written with one) goes into the bag, so
    ``ros2 bag play`` publishes a transient-local topic such as ``/map`` latched again.
    """

    def __init__(self, path: Path, types: Interfaces | None = None) -> None:
        if path.exists():
            raise BadInputError(f"{path} exists: a rosbag2 is a new folder")
        self.path = path
        self._types = types or interfaces()
        self._writer: Writer | None = Writer(path, version=8, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._connections: dict[tuple[str, str], Any] = {}
        self.count = 0

    def write(self, topic: str, ros_type: str, timestamp_ns: int, cdr: bytes,
              qos: Qos | None = None) -> None:
        """Append one message of ``ros_type`` on ``topic`` (received at ``timestamp_ns``).

        ``qos`` is the publisher's offered QoS, recorded with the topic's first message (None:
        none recorded, and players use ROS 2's default). CdrError for a type with no
        message definition.
        """
        if self._writer is None:
            raise RuntimeError(f"{self.path} is closed")
        conn = self._connections.get((topic, ros_type))
        if conn is None:
            conn = self._writer.add_connection(
                topic, ros_type, msgdef=self._types.msgdef(ros_type),
                rihs01=self._types.type_hash(ros_type),
                offered_qos_profiles=() if qos is None else (_bag_qos(qos),))
            self._connections[(topic, ros_type)] = conn
        self._writer.write(conn, timestamp_ns, cdr)
        self.count += 1

    def close(self) -> None:
        """Finish the bag (its metadata.yaml and the MCAP summary); idempotent."""
        writer, self._writer = self._writer, None
        if writer is not None:
            writer.close()


def bag_qos(path: Path) -> dict[str, list[Qos]]:
    """The offered QoS profiles a rosbag2 holds, per topic."""
    from rosbags.rosbag2 import Reader

    out: dict[str, list[Qos]] = {}
    with Reader(path) as reader:
        for conn in reader.connections:
            profiles = getattr(conn.ext, "offered_qos_profiles", [])
            out.setdefault(conn.topic, []).extend(
                Qos(depth=p.depth,
                    durability=(Durability.TRANSIENT_LOCAL
                                if p.durability is QosDurability.TRANSIENT_LOCAL
                                else Durability.VOLATILE),
                    reliability=(Reliability.BEST_EFFORT
                                 if p.reliability is QosReliability.BEST_EFFORT
                                 else Reliability.RELIABLE)) for p in profiles)
    return out


def read_bag(path: Path) -> Iterator[tuple[str, str, int, dict[str, Any]]]:
    """Every message of a rosbag2: ``(topic, type, timestamp ns, message as dicts)``."""
    from rosbags.rosbag2 import Reader

    types = interfaces()
    with Reader(path) as reader:
        for conn, stamp, data in reader.messages():
            yield conn.topic, conn.msgtype, stamp, types.decode(conn.msgtype, bytes(data))

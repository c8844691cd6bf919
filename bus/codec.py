"""The wire format: UTF-8 JSON derived from the message dataclasses' fields, validated strictly.

A payload is one JSON object ``{"schema": "krr.pose/1", "stamp": 12.5, ...fields}``. The
encoder and decoder of each message type are compiled once from `dataclasses.fields` and the
type hints (floats, ints, bools, strings, enums by value, ``X | None``, ``tuple[X, ...]``,
fixed ``tuple[X, Y]``, ``Mapping[str, X]``, and nested dataclasses and named tuples as JSON
objects without a schema), so a new field reaches the wire without codec changes. Decoding
rejects anything that does not match exactly (bad UTF-8 or JSON, unknown schema, missing or
extra fields, wrong types, NaN or infinity, bool where a number is expected) with a one-line
`PayloadError`. JSON numbers without a fraction are accepted for float fields (other clients
write ``1`` for ``1.0``). No pickle, no eval.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import math
import types
import typing
from collections.abc import Callable, Mapping
from functools import cache
from typing import Any, TypeVar, cast

from bus.errors import PayloadError
from bus.messages import MESSAGE_TYPES, Message

M = TypeVar("M")

_Conv = Callable[[Any, str], Any]
"""A converter: (value, field path for error messages) -> converted value."""

SCHEMAS: dict[str, type] = {cls.SCHEMA: cls for cls in MESSAGE_TYPES}  # type: ignore[attr-defined]
"""Schema tag -> message class."""


class _Invalid(Exception):
    """Internal: a value did not match its type (turned into one PayloadError line)."""


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _fail(path: str, expected: str, value: Any) -> typing.NoReturn:
    raise _Invalid(f"{path}: expected {expected}, got {type(value).__name__} {_short(value)}")


# --- converters per type hint ----------------------------------------------------------------


def _float(value: Any, path: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (float, int)):
        _fail(path, "a number", value)
    out = float(value)
    if not math.isfinite(out):
        raise _Invalid(f"{path}: non-finite number {out!r} is not allowed")
    return out


def _int(value: Any, path: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        _fail(path, "an integer", value)
    return value


def _str(value: Any, path: str) -> str:
    if not isinstance(value, str):
        _fail(path, "a string", value)
    return value


def _bool(value: Any, path: str) -> bool:
    if not isinstance(value, bool):
        _fail(path, "true or false", value)
    return value


def _none(value: Any, path: str) -> None:
    if value is not None:
        _fail(path, "null", value)


_SCALARS: dict[Any, tuple[_Conv, _Conv]] = {
    float: (_float, _float),
    int: (_int, _int),
    str: (_str, _str),
    bool: (_bool, _bool),
    type(None): (_none, _none),
}


def _enum_pair(cls: type[enum.Enum]) -> tuple[_Conv, _Conv]:
    names = ", ".join(repr(m.value) for m in cls)

    def enc(value: Any, path: str) -> Any:
        if not isinstance(value, cls):
            _fail(path, cls.__name__, value)
        return value.value

    def dec(value: Any, path: str) -> Any:
        try:
            return cls(value)
        except (ValueError, TypeError):
            raise _Invalid(f"{path}: {_short(value)} is not one of {names}") from None

    return enc, dec


_FLOAT_ONLY = frozenset({float})


def _all_finite_floats(value: Any) -> bool:
    """True when every element is exactly a finite float (the common case of lidar ranges)."""
    # One pass over the types in C; a sum of finite floats is finite unless it overflows
    # (which only sends the value down the per-element path, where each is checked alone).
    return set(map(type, value)) <= _FLOAT_ONLY and math.isfinite(sum(value))


def _var_tuple_pair(item: Any) -> tuple[_Conv, _Conv]:
    enc_i, dec_i = _pair(item)
    # Bulk path for tuple[float, ...]: scans and poses are most of the traffic, and building an
    # f-string path per element cost about a quarter of the simulated loop's CPU. The per-element
    # path still runs whenever the bulk check fails, so error messages name the bad element.
    bulk = item is float

    def enc(value: Any, path: str) -> Any:
        if not isinstance(value, (tuple, list)):
            _fail(path, "a sequence", value)
        if bulk and _all_finite_floats(value):
            return list(value)
        return [enc_i(v, f"{path}[{i}]") for i, v in enumerate(value)]

    def dec(value: Any, path: str) -> Any:
        if not isinstance(value, list):
            _fail(path, "an array", value)
        if bulk and _all_finite_floats(value):
            return tuple(value)
        return tuple(dec_i(v, f"{path}[{i}]") for i, v in enumerate(value))

    return enc, dec


def _fixed_tuple_pair(items: tuple[Any, ...]) -> tuple[_Conv, _Conv]:
    pairs = [_pair(t) for t in items]
    n = len(pairs)

    def check(value: Any, path: str, kinds: tuple[type, ...]) -> None:
        if not isinstance(value, kinds):
            _fail(path, f"an array of {n}", value)
        if len(value) != n:  # type: ignore[arg-type]
            raise _Invalid(f"{path}: expected {n} elements, got {len(value)}")  # type: ignore[arg-type]

    def enc(value: Any, path: str) -> Any:
        check(value, path, (tuple, list))
        items = enumerate(zip(pairs, value, strict=True))
        return [p[0](v, f"{path}[{i}]") for i, (p, v) in items]

    def dec(value: Any, path: str) -> Any:
        check(value, path, (list,))
        items = enumerate(zip(pairs, value, strict=True))
        return tuple(p[1](v, f"{path}[{i}]") for i, (p, v) in items)

    return enc, dec


def _mapping_pair(key: Any, item: Any) -> tuple[_Conv, _Conv]:
    if key is not str:
        raise TypeError(f"mapping keys must be str, not {key!r}")
    enc_i, dec_i = _pair(item)

    def enc(value: Any, path: str) -> Any:
        if not isinstance(value, Mapping):
            _fail(path, "a mapping", value)
        out = {}
        for k, v in value.items():
            out[_str(k, f"{path} key")] = enc_i(v, f"{path}[{k!r}]")
        return out

    def dec(value: Any, path: str) -> Any:
        if not isinstance(value, dict):
            _fail(path, "an object", value)
        return types.MappingProxyType({k: dec_i(v, f"{path}[{k!r}]") for k, v in value.items()})

    return enc, dec


def _union_pair(options: tuple[Any, ...]) -> tuple[_Conv, _Conv]:
    # None first, so `X | None` never tries X on a null.
    ordered = sorted(options, key=lambda t: t is not type(None))
    pairs = [_pair(t) for t in ordered]
    label = " or ".join(getattr(t, "__name__", str(t)) for t in ordered)

    def pick(which: int, value: Any, path: str) -> Any:
        for p in pairs:
            try:
                return p[which](value, path)
            except _Invalid:
                continue
        _fail(path, label, value)

    return (lambda v, p: pick(0, v, p)), (lambda v, p: pick(1, v, p))


def _is_named_tuple(hint: Any) -> bool:
    return isinstance(hint, type) and issubclass(hint, tuple) and hasattr(hint, "_fields")


def _dataclass_pair(cls: type) -> tuple[_Conv, _Conv]:
    """A nested dataclass or named tuple: a JSON object of its fields."""
    fields, required = _fields(cls)

    def enc(value: Any, path: str) -> Any:
        if not isinstance(value, cls):
            _fail(path, cls.__name__, value)
        return {name: e(getattr(value, name), f"{path}.{name}") for name, (e, _) in fields.items()}

    def dec(value: Any, path: str) -> Any:
        if not isinstance(value, dict):
            _fail(path, "an object", value)
        return _build(cls, fields, required, value, path, skip=())

    return enc, dec


@cache
def _pair(hint: Any) -> tuple[_Conv, _Conv]:
    """The (encoder, decoder) of one type hint, compiled once."""
    if hint in _SCALARS:
        return _SCALARS[hint]
    if isinstance(hint, type) and issubclass(hint, enum.Enum):
        return _enum_pair(hint)
    if (dataclasses.is_dataclass(hint) and isinstance(hint, type)) or _is_named_tuple(hint):
        return _dataclass_pair(hint)
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return _var_tuple_pair(args[0])
        return _fixed_tuple_pair(args)
    if origin in (dict, Mapping):
        return _mapping_pair(args[0], args[1])
    if origin in (typing.Union, types.UnionType):
        return _union_pair(args)
    raise TypeError(f"bus.codec cannot encode type hint {hint!r}")


@cache
def _fields(cls: type) -> tuple[dict[str, tuple[_Conv, _Conv]], frozenset[str]]:
    """Field name -> converters, and the required names, of a dataclass or named tuple."""
    hints = typing.get_type_hints(cls)
    if _is_named_tuple(cls):
        named: Any = cls
        names: tuple[str, ...] = named._fields
        return ({n: _pair(hints[n]) for n in names},
                frozenset(n for n in names if n not in named._field_defaults))
    convs: dict[str, tuple[_Conv, _Conv]] = {}
    required: set[str] = set()
    for f in dataclasses.fields(cls):
        convs[f.name] = _pair(hints[f.name])
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            required.add(f.name)
    return convs, frozenset(required)


def _build(
    cls: type,
    fields: dict[str, tuple[_Conv, _Conv]],
    required: frozenset[str],
    obj: dict[str, Any],
    path: str,
    skip: tuple[str, ...],
) -> Any:
    where = f" in {path}" if path else ""
    extra = sorted(k for k in obj if k not in fields and k not in skip)
    if extra:
        raise _Invalid(f"unknown field {extra[0]!r}{where}")
    missing = sorted(required.difference(obj))
    if missing:
        raise _Invalid(f"missing field {missing[0]!r}{where}")
    prefix = f"{path}." if path else ""
    kwargs = {k: fields[k][1](v, prefix + k) for k, v in obj.items() if k not in skip}
    try:
        return cls(**kwargs)
    except (ValueError, TypeError) as exc:
        raise _Invalid(f"{path}: {exc}" if path else str(exc)) from None


# --- public API ------------------------------------------------------------------------------


def to_json_obj(msg: Message) -> dict[str, Any]:
    """The JSON object of a message (``schema`` first); raises PayloadError on a bad value."""
    cls = type(msg)
    schema = getattr(cls, "SCHEMA", None)
    if SCHEMAS.get(schema) is not cls:  # type: ignore[arg-type]
        raise PayloadError(f"cannot encode {cls.__name__}: not a bus message type")
    fields, _ = _fields(cast(type, cls))
    try:
        body = {name: e(getattr(msg, name), name) for name, (e, _) in fields.items()}
    except _Invalid as exc:
        raise PayloadError(f"cannot encode {schema}: {exc}") from None
    return {"schema": schema, **body}


class _ReprCache(dict[float, str]):
    """``repr`` of floats met before: lidar ranges are rounded to millimetres, so they repeat."""

    def __missing__(self, key: float) -> str:
        if len(self) >= _REPR_CACHE_MAX:
            self.clear()
        text = self[key] = float.__repr__(key)
        return text


_REPR_CACHE_MAX = 65_536
_REPRS = _ReprCache()
_BULK_MIN = 32
"""Float arrays at least this long are written through the repr cache (scans, not poses)."""
_NUMERIC = (float, int, bool, type(None))


@cache
def _bulk_fields(cls: type) -> frozenset[str]:
    """Top-level ``tuple[float, ...]`` fields of a message whose other fields are all numbers.

    Only such messages take the fast path: their JSON holds no string but the schema tag, so a
    placeholder string stands for each array unambiguously.
    """
    hints = typing.get_type_hints(cls)
    bulk, others = set(), []
    for f in dataclasses.fields(cls):
        hint = hints[f.name]
        if typing.get_origin(hint) is tuple and typing.get_args(hint) == (float, Ellipsis):
            bulk.add(f.name)
        else:
            others.append(hint)
    numeric = all(h in _NUMERIC or (typing.get_origin(h) in (typing.Union, types.UnionType)
                                    and all(a in _NUMERIC for a in typing.get_args(h)))
                  for h in others)
    return frozenset(bulk) if numeric else frozenset()


def _dumps(obj: Any) -> str:
    return json.dumps(obj, separators=(",", ":"), ensure_ascii=False, allow_nan=False)


def encode(msg: Message) -> bytes:
    """Encode a message as compact UTF-8 JSON; raises PayloadError on a bad value (e.g. NaN).

    Long float arrays (lidar ranges) are written from a cache of float reprs, several times
    faster than `json` formatting each float; the bytes are exactly what `json.dumps` writes.
    """
    obj = to_json_obj(msg)
    bulk = _bulk_fields(cast(type, type(msg)))
    if bulk:
        arrays = {}
        for name in bulk:
            value = obj[name]
            # -0.0 == 0.0 as dict keys, and their reprs differ: arrays with a zero go by json.
            if len(value) >= _BULK_MIN and 0.0 not in value:
                arrays[name] = "[" + ",".join(map(_REPRS.__getitem__, value)) + "]"
                obj[name] = "@" + name
        if arrays:
            text = _dumps(obj)
            for name, array in arrays.items():
                text = text.replace(f'"@{name}"', array, 1)
            return text.encode()
    return _dumps(obj).encode()


def _reject_constant(name: str) -> Any:
    raise _Invalid(f"non-finite number {name} is not allowed")


def from_json_obj(obj: Any, expected_type: type[M] | None = None) -> M:
    """Validate a parsed JSON object and build its message (see `decode`)."""
    try:
        if not isinstance(obj, dict):
            raise _Invalid(f"expected a JSON object, got {type(obj).__name__}")
        schema = obj.get("schema")
        if not isinstance(schema, str):
            raise _Invalid("missing or non-string 'schema'")
        cls = SCHEMAS.get(schema)
        if cls is None:
            raise _Invalid(f"unknown schema {_short(schema)}")
        if expected_type is not None and cls is not expected_type:
            want = getattr(expected_type, "SCHEMA", expected_type.__name__)
            raise _Invalid(f"expected schema {want!r}, got {schema!r}")
        fields, required = _fields(cls)
    except _Invalid as exc:
        raise PayloadError(f"bad payload: {exc}") from None
    try:
        msg: M = _build(cls, fields, required, obj, "", skip=("schema",))
    except _Invalid as exc:
        raise PayloadError(f"bad {schema} payload: {exc}") from None
    return msg


def decode(data: bytes | bytearray | memoryview | str, expected_type: type[M] | None = None) -> M:
    """Decode and validate one payload.

    Args:
        data: The payload (UTF-8 JSON bytes; a str is accepted as already decoded text).
        expected_type: When given, the payload's schema must be this class's.

    Returns:
        The message, an instance of the class its ``schema`` names.

    Raises:
        PayloadError: One line naming what is wrong (JSON, schema, field, type, value).
    """
    try:
        text = data if isinstance(data, str) else bytes(data).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise PayloadError(f"bad payload: not UTF-8 ({exc.reason} at byte {exc.start})") from None
    try:
        obj = json.loads(text, parse_constant=_reject_constant)
    except _Invalid as exc:
        raise PayloadError(f"bad payload: {exc}") from None
    except (json.JSONDecodeError, RecursionError) as exc:
        detail = exc.msg if isinstance(exc, json.JSONDecodeError) else "nested too deeply"
        raise PayloadError(f"bad payload: not JSON ({detail})") from None
    return from_json_obj(obj, expected_type)

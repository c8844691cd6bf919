"""Every message type round-trips through the codec; strategies derived from the type hints."""

from __future__ import annotations

import dataclasses
import enum
import json
import math
import types
import typing
from collections.abc import Mapping
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bus import codec
from bus.errors import PayloadError
from bus.messages import MESSAGE_TYPES

FLOATS = st.floats(allow_nan=False, allow_infinity=False, width=64)
TEXT = st.text(max_size=12)
NINE = "covariance"  # fields that must hold 3x3 = 9 numbers


def strategy(hint: Any, name: str = "") -> st.SearchStrategy[Any]:
    if hint is float:
        return FLOATS
    if hint is int:
        return st.integers(min_value=-(2**53), max_value=2**53)
    if hint is str:
        return TEXT
    if hint is bool:
        return st.booleans()
    if hint is type(None):
        return st.none()
    if isinstance(hint, type) and issubclass(hint, enum.Enum):
        return st.sampled_from(list(hint))
    if dataclasses.is_dataclass(hint) or _is_named_tuple(hint):
        return builds(hint)
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            if name == NINE:
                return st.tuples(*[strategy(args[0])] * 9)
            return st.lists(strategy(args[0]), max_size=6).map(tuple)
        return st.tuples(*[strategy(a) for a in args])
    if origin in (dict, Mapping):
        return st.dictionaries(TEXT, strategy(args[1]), max_size=4)
    if origin in (typing.Union, types.UnionType):
        return st.one_of(*[strategy(a, name) for a in args])
    raise TypeError(f"no strategy for {hint!r}")


def _is_named_tuple(hint: Any) -> bool:
    return isinstance(hint, type) and issubclass(hint, tuple) and hasattr(hint, "_fields")


def builds(cls: type) -> st.SearchStrategy[Any]:
    hints = typing.get_type_hints(cls)
    names: tuple[str, ...] = (
        cls._fields if _is_named_tuple(cls)
        else tuple(f.name for f in dataclasses.fields(cls)))
    return st.fixed_dictionaries(
        {name: strategy(hints[name], name) for name in names}
    ).map(lambda kw: cls(**kw))


def same(a: Any, b: Any) -> bool:
    """Equality that treats int-valued floats and mappings as the codec does."""
    return bool(codec.to_json_obj(a) == codec.to_json_obj(b)) and a == b


@pytest.mark.parametrize("cls", MESSAGE_TYPES, ids=lambda c: c.__name__)
@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_round_trip(cls: type, data: st.DataObject) -> None:
    msg = data.draw(builds(cls))
    payload = codec.encode(msg)
    obj = json.loads(payload.decode("utf-8"))
    assert obj["schema"] == cls.SCHEMA  # type: ignore[attr-defined]
    assert "stamp" in obj
    back = codec.decode(payload, cls)
    assert type(back) is cls
    assert same(back, msg)
    assert codec.encode(back) == payload


@pytest.mark.parametrize("cls", MESSAGE_TYPES, ids=lambda c: c.__name__)
@settings(max_examples=25, deadline=None)
@given(data=st.data())
def test_any_single_field_corruption_is_a_payload_error_or_valid(
    cls: type, data: st.DataObject
) -> None:
    """Replacing one field by junk never crashes the decoder with anything but PayloadError."""
    msg = data.draw(builds(cls))
    obj = codec.to_json_obj(msg)
    field = data.draw(st.sampled_from(sorted(obj)))
    obj[field] = data.draw(
        st.one_of(st.none(), st.booleans(), st.integers(), FLOATS, TEXT,
                  st.lists(st.integers(), max_size=3), st.dictionaries(TEXT, st.integers(),
                                                                       max_size=2))
    )
    try:
        back = codec.decode(json.dumps(obj).encode())
    except PayloadError as exc:
        assert "\n" not in str(exc)
    else:
        assert dataclasses.is_dataclass(back)


MILLIS = st.integers(min_value=0, max_value=12_000).map(lambda i: round(i / 1000, 3))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.one_of(MILLIS, FLOATS, st.sampled_from([0.0, -0.0, 1.0])),
                min_size=0, max_size=400))
def test_long_float_arrays_are_written_exactly_as_json_writes_them(ranges: list[float]) -> None:
    from bus.messages import Scan

    scan = Scan(stamp=1.5, angle_min=-3.0, angle_increment=0.01, range_max=12.0,
                ranges=tuple(ranges))
    plain = json.dumps(codec.to_json_obj(scan), separators=(",", ":"), ensure_ascii=False,
                       allow_nan=False).encode()
    assert codec.encode(scan) == plain
    assert codec.encode(scan) == plain  # again, from the repr cache
    back = codec.decode(plain, Scan)
    assert [math.copysign(1.0, v) for v in back.ranges] == [math.copysign(1.0, v)
                                                           for v in ranges]
    assert back == scan

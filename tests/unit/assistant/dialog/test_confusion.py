"""`assistant.dialog.confusion`: the smoothed confusion model, its limit, and leave-one-out."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from assistant.dialog.confusion import (
    LooRow,
    SlotConfusion,
    best_strength,
    column,
    format_table,
    loo_table,
)
from assistant.dialog.pomdp import ObservationParams, heard_value_likelihood
from speech.calibration import BIN_EDGES

ROOMS = ("room1", "room2", "room3")
VALUES = (("coke",), ROOMS, ("bob",))
VIDX = np.array([[0, r, 0] for r in range(3)], dtype=np.int64)  # one request per room


def _conf(counts: list[list[list[int]]], values: tuple[str, ...] = ROOMS) -> SlotConfusion:
    return SlotConfusion("room", values, BIN_EDGES,
                         tuple(tuple(tuple(r) for r in m) for m in counts))


def _one_bin(mat: list[list[int]], b: int = 3) -> SlotConfusion:
    zero = [[0] * len(mat) for _ in mat]
    return _conf([mat if i == b else zero for i in range(4)])


def test_known_answer_of_one_bin() -> None:
    # said room3 six times: heard room3 twice, room2 four times; rule accuracy 0.8, k = 2
    conf = _one_bin([[0, 0, 0], [0, 0, 0], [0, 4, 2]])
    col = column(conf, ROOMS, "room2", 0.8, 2.0, confidence=0.99)
    # said room3: its accuracy (2 + 2 * 0.8) / (6 + 2) = 0.45, and all 4 of its mistakes were
    # room2: (1 - 0.45) (4 + 2 / 2) / (4 + 2); said room1 and room2 are unmeasured: the rule
    assert col == pytest.approx([0.1, 0.8, 0.55 * 5 / 6])
    # another bin holds none of them: the rule
    assert column(conf, ROOMS, "room2", 0.8, 2.0, confidence=0.6) == pytest.approx(
        [0.1, 0.8, 0.1])
    # without a confidence every bin is pooled
    assert column(conf, ROOMS, "room2", 0.8, 2.0)[2] == pytest.approx(0.55 * 5 / 6)


def test_values_in_another_order_are_matched_by_name() -> None:
    conf = _one_bin([[0, 0, 0], [0, 0, 0], [0, 4, 2]])
    col = column(conf, ("room3", "room2", "room1"), "room2", 0.8, 2.0, confidence=0.99)
    assert col == pytest.approx([0.55 * 5 / 6, 0.8, 0.1])


counts_3x3 = st.lists(st.lists(st.lists(st.integers(0, 30), min_size=3, max_size=3),
                               min_size=3, max_size=3), min_size=4, max_size=4)


@settings(max_examples=60, deadline=None)
@given(counts=counts_3x3, acc=st.floats(0.05, 0.99), unk=st.floats(0.0, 0.9),
       k=st.floats(0.01, 1e4), confidence=st.one_of(st.none(), st.floats(0.0, 1.0)))
def test_a_likelihood_row_sums_to_one_over_what_can_be_heard(
        counts: list[list[list[int]]], acc: float, unk: float, k: float,
        confidence: float | None) -> None:
    params = ObservationParams(value_accuracy=acc, value_unknown=unk,
                               confusion=(_conf(counts),), confusion_strength=k)
    rows = [heard_value_likelihood(params, VALUES, VIDX, "room", h, confidence) for h in ROOMS]
    total = np.sum(rows, axis=0) + heard_value_likelihood(params, VALUES, VIDX, "room", None)
    assert total == pytest.approx(np.ones(3))
    assert all((r > 0).all() for r in rows)


@settings(max_examples=40, deadline=None)
@given(counts=counts_3x3, acc=st.floats(0.05, 0.99), heard=st.sampled_from(ROOMS),
       confidence=st.one_of(st.none(), st.floats(0.0, 1.0)))
def test_the_smoothed_model_is_the_rule_at_infinite_strength(
        counts: list[list[list[int]]], acc: float, heard: str, confidence: float | None) -> None:
    rule = ObservationParams(value_accuracy=acc)
    inf = dataclasses.replace(rule, confusion=(_conf(counts),))
    strong = dataclasses.replace(inf, confusion_strength=1e12)
    want = heard_value_likelihood(rule, VALUES, VIDX, "room", heard, confidence)
    assert heard_value_likelihood(inf, VALUES, VIDX, "room", heard, confidence) == pytest.approx(
        want, abs=0)
    assert heard_value_likelihood(strong, VALUES, VIDX, "room", heard, confidence
                                  ) == pytest.approx(want, rel=1e-6)


def test_a_strength_must_be_positive() -> None:
    from bus.errors import BadInputError

    with pytest.raises(BadInputError, match="confusion_strength"):
        ObservationParams(confusion_strength=0.0)


def test_leave_one_out_known_answer() -> None:
    # one bin: said room1 heard room1 three times, room2 twice, room3 once; accuracy 0.5, k = 1
    conf = _one_bin([[3, 2, 1], [0, 0, 0], [0, 0, 0]])
    acc = [[0.5] * 4]
    (row_k1, row_inf) = loo_table([conf], acc, strengths=(1.0, math.inf))
    right = (2 + 0.5) / (5 + 1)  # a right one left out: 2 right of 5 left
    miss = 1 - (3 + 0.5) / (5 + 1)  # a mistake left out: 3 right of 5 left
    want = -(3 * math.log(right) + 2 * math.log(miss * (1 + 0.5) / (2 + 1))
             + math.log(miss * (0 + 0.5) / (2 + 1))) / 6
    assert row_k1 == LooRow(1.0, pytest.approx(want), 6)  # type: ignore[arg-type]
    assert row_inf.log_loss == pytest.approx(-(3 * math.log(0.5) + 3 * math.log(0.25)) / 6)
    assert best_strength((row_k1, row_inf)) == math.inf  # 1.40 > 1.04: the rule wins here


def test_accuracy_is_smoothed_and_floored_and_mistakes_follow_the_counts() -> None:
    from assistant.dialog.confusion import rule_column, smoothed_column

    counts = np.array([[30, 9, 1], [0, 40, 0], [0, 0, 40]])
    col = smoothed_column(counts, 1, rule_column(3, 1, 0.8), 2.0)  # heard room2
    assert col[1] == pytest.approx(0.99)  # 41.6 / 42 right, floored at 1 - 1 %
    room1 = (30 + 1.6) / (40 + 2)
    assert col[0] == pytest.approx((1 - room1) * (9 + 1) / (10 + 2))  # room1's usual mistake
    never = smoothed_column(counts, 0, rule_column(3, 0, 0.8), 2.0)  # room2 never heard room1
    assert never[1] == pytest.approx(0.01 * (0 + 1) / (0 + 2))  # the floor's uniform share


def test_counts_that_say_more_than_the_rule_choose_a_finite_strength() -> None:
    # room3 is always heard as room2 when it is misheard: the rule spreads it over two rooms
    conf = _one_bin([[20, 0, 0], [0, 20, 0], [0, 10, 10]])
    table = loo_table([conf], [[2 / 3 + 0.2] * 4])
    assert best_strength(table) < math.inf
    text = format_table(table, best_strength(table))
    assert "(chosen)" in text and "inf (accuracy rule)" in text


def test_no_counts_choose_the_rule() -> None:
    assert best_strength(loo_table([], [])) == math.inf

"""The experiments' simulated recognition is better than chance on every slot."""

from __future__ import annotations

import numpy as np
import pytest

from assistant.dialog.pomdp import ActionKind, ObservationParams, build_model
from bus.errors import BadInputError
from experiments.table1 import SIM_PARAMS, SLOT_SIZES, sim_accuracy
from speech.protocols import SLOTS

VALUES = {"item": ("coke", "coffee", "soda"), "room": tuple(f"room{i}" for i in range(1, 6)),
          "person": ("john", "bob")}


def _model():  # type: ignore[no-untyped-def]
    reqs = [(i, r, p) for i in VALUES["item"] for r in VALUES["room"] for p in VALUES["person"]]
    n = len(reqs)
    return build_model(reqs, np.full(n, 1 / n), np.eye(n), SIM_PARAMS)


def test_no_slot_hears_a_wrong_value_more_often_than_the_right_one() -> None:
    model = _model()
    for a, spec in enumerate(model.actions):
        if spec.kind is not ActionKind.ASK:
            continue
        k = SLOTS.index(spec.slot or "")
        lo = model.slot_offset(spec.slot or "")
        block = model.obs_prob[a, :, lo:lo + len(model.values[k])]  # [states, values]
        right = block[np.arange(model.n), model.value_index[:, k]]
        wrong = block.copy()
        wrong[np.arange(model.n), model.value_index[:, k]] = -1.0
        assert (right > wrong.max(axis=1)).all(), spec.slot
        heard = 1 - SIM_PARAMS.value_unknown
        assert (right / heard > 1 / len(model.values[k])).all(), spec.slot
        # the errors are spread evenly over the other values
        others = np.sort(block, axis=1)[:, :-1]
        assert np.allclose(others, others[:, :1])


def test_each_slot_has_its_own_rate_above_chance() -> None:
    for slot, m in SLOT_SIZES:
        assert SIM_PARAMS.accuracy_of(slot) == sim_accuracy(m) > 1 / m
    assert SIM_PARAMS.accuracy_of("person") > 0.5  # the wrong person is the less likely one


def test_slot_likelihood_uses_the_slots_rate() -> None:
    model = _model()
    heard = model.slot_likelihood("person", "bob")
    bob = np.array([r[2] == "bob" for r in model.requests])
    assert heard[bob][0] == pytest.approx(0.9 * SIM_PARAMS.accuracy_of("person"))
    assert heard[~bob][0] == pytest.approx(0.9 * (1 - SIM_PARAMS.accuracy_of("person")))


def test_a_slot_rate_outside_zero_one_is_bad_input() -> None:
    with pytest.raises(BadInputError, match=r"slot_accuracy\[room\]"):
        ObservationParams(slot_accuracy=(("room", 1.5),))

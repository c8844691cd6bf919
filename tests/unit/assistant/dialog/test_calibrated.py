"""The dialog channel from a calibration: pooled rates and the floor that keeps every
observation possible."""

from __future__ import annotations

from types import MappingProxyType

import numpy as np
import pytest

from assistant.dialog.calibrated import FLOOR, floored, params_from
from assistant.dialog.pomdp import build_model
from speech.calibration import measure
from speech.protocols import Observation, ObservationKind, PromptKind, Recognition, Vocabulary

VOCAB = Vocabulary(("coffee", "coke", "soda"), ("room1", "room2"), ("bob", "john"))
REQUESTS = [(i, r, p) for i in VOCAB.items for r in VOCAB.rooms for p in VOCAB.persons]


def _all_right(n: int = 50):  # type: ignore[no-untyped-def]
    values = Recognition(Observation(ObservationKind.VALUES, MappingProxyType(
        {"item": "coke", "room": "room1", "person": "bob"})), "", "x")
    yes = Recognition(Observation(ObservationKind.YES), "", "x")
    truth = {"item": "coke", "room": "room1", "person": "bob"}
    return measure("x", VOCAB, [(PromptKind.REQUEST, truth, values)] * n
                   + [(PromptKind.CONFIRM, {"item": True}, yes)] * n)


def test_the_floor_keeps_every_outcome_possible() -> None:
    right, other, unusable = floored(1.0, 0.0, 0.0)
    assert min(right, other, unusable) >= FLOOR / (1 + 2 * FLOOR) - 1e-12
    assert right + other + unusable == pytest.approx(1.0)


def test_a_recogniser_never_wrong_still_gets_a_chance_of_mishearing() -> None:
    params = params_from(_all_right())
    assert params.value_accuracy < 1.0 and params.value_unknown > 0.0
    assert params.confirm_accuracy < 1.0 and params.confirm_unknown > 0.0
    model = build_model(REQUESTS, np.ones(len(REQUESTS)), np.full((12, 12), 0.9), params,
                        vocabulary=VOCAB)
    questions = [a for a, s in enumerate(model.actions) if s.kind.value != "serve"]
    for a in questions:  # every observation an action can produce has a likelihood > 0
        assert np.all(model.obs_prob[a][:, model.obs_mask[a]] > 0), model.actions[a]


def test_measured_rates_below_the_floor_are_raised_and_others_kept() -> None:
    params = params_from(_all_right(), floor=0.05)
    assert params.value_unknown == pytest.approx(0.05 / 1.1)
    assert params.value_accuracy == pytest.approx(1 / 1.05)


def test_nothing_measured_is_no_information() -> None:
    empty = measure("x", VOCAB, [])
    params = params_from(empty)
    assert params.value_accuracy == pytest.approx(0.5)
    assert params.value_unknown == pytest.approx(1 / 3)

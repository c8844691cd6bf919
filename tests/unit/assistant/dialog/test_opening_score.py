"""The belief's top value after the opening, per slot, beside the 1-best (speech-eval)."""

from __future__ import annotations

import numpy as np

from assistant.dialog.opening_score import opening_belief, score_openings
from assistant.dialog.pomdp import ObservationParams
from speech.protocols import Observation, ObservationKind

from .conftest import ITEMS, PERSONS, ROOMS, prior, requests

VALUES = (ITEMS, ROOMS, PERSONS)
INDEX = np.array([[VALUES[k].index(r[k]) for k in range(3)] for r in requests()],
                 dtype=np.int64)
CHANNEL = ObservationParams(value_accuracy=0.9, value_unknown=0.1)


def _heard(conf: float = 0.9, **slots: str) -> Observation:
    return Observation(ObservationKind.VALUES, slots, conf)


def test_the_prior_names_a_room_the_recogniser_missed() -> None:
    # bob's office is room2 (prior 0.6): the room was not heard, the belief still has it
    said = {"item": "coke", "room": "room2", "person": "bob"}
    scores = score_openings([(said, _heard(item="coke", person="bob"))], prior(), VALUES,
                            INDEX, CHANNEL, "test")
    assert (scores.slots["room"].one_best, scores.slots["room"].belief_top) == (0, 1)
    assert (scores.slots["item"].one_best, scores.slots["item"].belief_top) == (1, 1)
    assert scores.slots["all"].said == 3 and scores.slots["all"].belief_top == 3
    data = scores.to_json()
    assert data["belief_top_accuracy"] == {"item": 1.0, "room": 1.0, "person": 1.0, "all": 1.0}
    assert data["opening_slot_accuracy"]["room"] == 0.0
    assert data["opening_slots"] == {"item": 1, "room": 1, "person": 1, "all": 3}
    assert data["belief_channel"] == "test"


def test_a_tie_at_the_top_is_not_right_and_unsaid_slots_are_not_counted() -> None:
    uniform = np.full(len(requests()), 1.0 / len(requests()))
    scores = score_openings([({"item": "coke"}, Observation.unknown())], uniform, VALUES,
                            INDEX, CHANNEL, "test")
    assert scores.slots["item"].said == 1 and scores.slots["item"].belief_top == 0
    assert scores.slots["room"].said == 0 and scores.rate("room", "belief_top") is None


def test_a_heard_value_against_the_prior_wins_when_clear() -> None:
    # john's office is room1; a clear "room four" moves the belief there
    said = {"room": "room4", "person": "john"}
    scores = score_openings([(said, _heard(room="room4", person="john"))], prior(), VALUES,
                            INDEX, CHANNEL, "test")
    assert scores.slots["room"].belief_top == 1


def test_the_opening_belief_is_normalised_and_the_prior_when_nothing_is_heard() -> None:
    b = opening_belief(prior(), VALUES, INDEX, CHANNEL, _heard(item="soda"))
    assert np.isclose(b.sum(), 1.0)
    same = opening_belief(prior(), VALUES, INDEX, CHANNEL, Observation.unknown())
    np.testing.assert_allclose(same, prior())

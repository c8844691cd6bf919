"""The dialog channel from a calibration: pooled and per-slot rates, confidence bins, and the
floor that keeps every observation possible."""

from __future__ import annotations

import dataclasses
from types import MappingProxyType

import numpy as np
import pytest

from assistant.dialog.belief import OPENING, marginals, update
from assistant.dialog.calibrated import FLOOR, MIN_COUNT, SHRINK, floored, params_from
from assistant.dialog.pomdp import ObservationParams, build_model
from bus.errors import BadInputError
from speech.calibration import measure
from speech.protocols import Observation, ObservationKind, PromptKind, Recognition, Vocabulary

VOCAB = Vocabulary(("coffee", "coke", "soda"), ("room1", "room2"), ("bob", "john"))
REQUESTS = [(i, r, p) for i in VOCAB.items for r in VOCAB.rooms for p in VOCAB.persons]
VOCAB3 = Vocabulary(("coke",), ("room1", "room2", "room3"), ("bob",))
REQS3 = [("coke", r, "bob") for r in VOCAB3.rooms]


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


def _request(conf: float, **heard: str) -> Recognition:
    return Recognition(Observation(ObservationKind.VALUES, MappingProxyType(heard), conf), "",
                       "x")


def _noisy(clear: int = 60, unsure: int = 30, person_errors: int = 12):  # type: ignore[no-untyped-def]
    """Clear recognitions always right; unsure ones (confidence .6) a third wrong on the item;
    the person misheard `person_errors` times among the clear ones' 60."""
    truth = {"item": "coke", "room": "room1", "person": "bob"}
    heard = [(PromptKind.REQUEST, truth, _request(0.99, item="coke", room="room1",
                                                  person="john" if k < person_errors else "bob"))
             for k in range(clear)]
    heard += [(PromptKind.REQUEST, {"item": "coke"},
               _request(0.6, item="soda" if k % 3 == 0 else "coke")) for k in range(unsure)]
    heard += [(PromptKind.CONFIRM, {"item": True}, Recognition(
        Observation(ObservationKind.YES), "", "x"))] * 50
    return measure("x", VOCAB, heard)


def _gain(params, conf: float, slot: str = "item", value: str = "coke") -> float:  # type: ignore[no-untyped-def]
    """How much hearing `value` at confidence `conf` raises its marginal from the prior."""
    model = build_model(REQUESTS, np.ones(len(REQUESTS)), np.full((12, 12), 0.9), params,
                        vocabulary=VOCAB)
    b = update(model.prior, OPENING, Observation(ObservationKind.VALUES, MappingProxyType(
        {slot: value}), conf), model)
    return marginals(b, model)[slot][value] - marginals(model.prior, model)[slot][value]


def test_a_low_confidence_word_weighs_less_than_a_clear_one() -> None:
    params = params_from(_noisy())
    assert [b[:2] for b in params.value_bins] == [(0.5, 0.8), (0.95, 1.0)]
    low, high = _gain(params, 0.6), _gain(params, 0.99)
    assert 0.0 < low < high
    assert params.accuracy_of("item", 0.6) < params.accuracy_of("item") < params.accuracy_of(
        "item", 0.99)


def test_a_thin_pooled_bin_is_left_out_and_the_slots_own_bin_shrinks_to_its_rate() -> None:
    params = params_from(_noisy(unsure=MIN_COUNT - 1))
    assert [b[:2] for b in params.value_bins] == [(0.95, 1.0)]
    pooled = dataclasses.replace(params, slot_bins=())
    assert pooled.accuracy_of("item", 0.6) == pooled.accuracy_of("item")
    # 19 unsure items, 7 of them wrong: (12 + SHRINK * the slot's rate) / (19 + SHRINK)
    want = (12 + SHRINK * pooled.accuracy_of("item")) / (19 + SHRINK)
    assert params.accuracy_of("item", 0.6) == pytest.approx(want)
    assert ("item", 0.5, 0.8, pytest.approx(want)) in params.slot_bins
    assert params_from(_noisy(unsure=MIN_COUNT - 1), shrink=1e12).accuracy_of(
        "item", 0.6) == pytest.approx(pooled.accuracy_of("item"))


def test_a_confidence_says_more_about_the_slot_it_was_measured_on() -> None:
    """Unsure items are a third wrong, unsure rooms never: the pooled bins lower both alike,
    the slots' own bins keep the room trusted."""
    truth = {"item": "coke", "room": "room1", "person": "bob"}
    heard = [(PromptKind.REQUEST, truth, _request(0.99, **truth))] * 60
    heard += [(PromptKind.REQUEST, {"item": "coke", "room": "room1"}, _request(
        0.6, item="soda" if k % 3 == 0 else "coke", room="room1")) for k in range(40)]
    params = params_from(measure("x", VOCAB, heard))
    pooled = dataclasses.replace(params, slot_bins=())
    assert pooled.accuracy_of("room", 0.6) < pooled.accuracy_of("room") - 0.02
    assert params.accuracy_of("room", 0.6) == pytest.approx(1 - FLOOR)  # 40 of 40 right
    assert params.accuracy_of("item", 0.6) < 0.8
    assert _gain(params, 0.6, "room", "room1") > _gain(pooled, 0.6, "room", "room1")


def test_a_slot_heard_worse_is_trusted_less() -> None:
    params = params_from(_noisy())
    acc = dict(params.slot_accuracy)
    assert acc["person"] == pytest.approx(48 / 60, abs=0.02) and acc["room"] > 0.98
    assert _gain(params, 0.99, "person", "bob") < _gain(params, 0.99, "room", "room1")
    model = build_model(REQUESTS, np.ones(len(REQUESTS)), np.full((12, 12), 0.9), params,
                        vocabulary=VOCAB)  # the policy plans on the per-slot rates too
    ask_person = model.actions.index(next(a for a in model.actions if a.slot == "person"))
    bob = model.value_obs("person", "bob")
    assert model.obs_prob[ask_person, 0, bob] == pytest.approx(
        (1 - params.unknown_of("person")) * acc["person"])
    assert dict(params.slot_unknown)["item"] == pytest.approx(params.unknown_of("item"))


def test_a_slot_measured_too_rarely_keeps_the_pooled_rates() -> None:
    params = params_from(_noisy(clear=MIN_COUNT - 1, unsure=0, person_errors=0))
    assert "person" not in dict(params.slot_accuracy)
    assert params.accuracy_of("person") == params.value_accuracy


def test_a_confidence_bin_outside_zero_one_is_refused() -> None:
    with pytest.raises(BadInputError, match=r"value_bins: bin \[0\.5, 1\.5\)"):
        ObservationParams(value_bins=((0.5, 1.5, 0.9),))
    with pytest.raises(BadInputError, match=r"slot_bins: item bin \[0\.5, 1\.5\)"):
        ObservationParams(slot_bins=(("item", 0.5, 1.5, 0.9),))
    with pytest.raises(BadInputError, match=r"slot_unknown\[item\]"):
        ObservationParams(slot_unknown=(("item", 1.0),))


def test_a_low_confidence_yes_weighs_less_than_a_clear_one() -> None:
    def yes(conf: float) -> Recognition:
        return Recognition(Observation(ObservationKind.YES, confidence=conf), "", "x")

    heard = [(PromptKind.CONFIRM, {"item": True}, yes(0.99))] * 30
    heard += [(PromptKind.CONFIRM, {"item": k % 3 != 0}, yes(0.6)) for k in range(30)]
    params = params_from(measure("x", VOCAB, heard))
    assert [b[:2] for b in params.confirm_bins] == [(0.5, 0.8), (0.95, 1.0)]
    model = build_model(REQUESTS, np.ones(len(REQUESTS)), np.full((12, 12), 0.9), params,
                        vocabulary=VOCAB)
    coke = next(a for a, s in enumerate(model.actions) if s.value == "coke")
    gain = {c: marginals(update(model.prior, coke, Observation(ObservationKind.YES,
                                                                 confidence=c), model),
                         model)["item"]["coke"] for c in (0.6, 0.99)}
    assert 1 / 3 < gain[0.6] < gain[0.99]


def test_the_policy_has_points_where_a_clear_opening_lands() -> None:
    """The belief update moves by the bin, so the solver starts from the openings heard at each
    bin's accuracy too, not only through the pooled channel it plans on."""
    from assistant.dialog.policy import partial_opening_beliefs

    params = params_from(_noisy())
    model = build_model(REQUESTS, np.ones(len(REQUESTS)), np.full((12, 12), 0.9), params,
                        vocabulary=VOCAB)
    pooled = build_model(REQUESTS, np.ones(len(REQUESTS)), np.full((12, 12), 0.9),
                         ObservationParams(params.value_accuracy, params.value_unknown,
                                           slot_accuracy=params.slot_accuracy,
                                           slot_unknown=params.slot_unknown),
                         vocabulary=VOCAB)
    starts, plain = partial_opening_beliefs(model), partial_opening_beliefs(pooled)
    assert len(starts) == len(plain) * (1 + len(params.value_bins))
    clear = update(model.prior, OPENING, Observation(ObservationKind.VALUES, MappingProxyType(
        {"item": "coke", "room": "room1", "person": "bob"}), 0.99), model)
    assert np.abs(starts - clear).sum(axis=1).min() < 1e-9
    assert np.abs(plain - clear).sum(axis=1).min() > 1e-3


def _confused() -> list[tuple[PromptKind, dict[str, str | bool], Recognition]]:
    """Openings where room3, when misheard, is always heard as room2."""
    heard: list[tuple[PromptKind, dict[str, str | bool], Recognition]] = []
    for room in ("room1", "room2", "room3"):
        heard += [(PromptKind.REQUEST, {"room": room}, _request(0.99, room=room))] * 30
    heard += [(PromptKind.REQUEST, {"room": "room3"}, _request(0.99, room="room2"))] * 10
    return heard


def test_a_file_without_confusion_counts_keeps_the_uniform_share() -> None:
    cal = measure("pocketsphinx", VOCAB3, _confused())
    old = dataclasses.replace(cal, cells={
        k: {s: dataclasses.replace(c, confusion={}) for s, c in slots.items()}
        for k, slots in cal.cells.items()})
    params = params_from(old)
    assert params.confusion == () and params.confusion_strength == float("inf")
    model = build_model(REQS3, np.ones(3), np.eye(3), params, vocabulary=VOCAB3)
    lik = model.slot_likelihood("room", "room2", 0.99)
    assert lik[0] == pytest.approx(lik[2])  # room1 and room3 alike


def test_measured_confusions_make_a_misheard_value_point_at_its_usual_source() -> None:
    params = params_from(measure("pocketsphinx", VOCAB3, _confused()))
    assert params.confusion_strength < float("inf")
    model = build_model(REQS3, np.ones(3), np.eye(3), params, vocabulary=VOCAB3)
    for confidence in (0.99, None):
        lik = model.slot_likelihood("room", "room2", confidence)
        assert lik[2] > 5 * lik[0], confidence  # room3 is heard as room2, room1 never is
        # the same row serves the planner (obs_prob) and the scaled manager's update
    ask_room = 1
    j = model.value_obs("room", "room2")
    assert model.obs_prob[ask_room, 2, j] > 5 * model.obs_prob[ask_room, 0, j]
    from assistant.dialog.scaled_model import of_model, slot_likelihood

    assert slot_likelihood(of_model(model), "room", "room2", 0.99) == pytest.approx(
        model.slot_likelihood("room", "room2", 0.99))

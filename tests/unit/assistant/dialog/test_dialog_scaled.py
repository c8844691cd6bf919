"""The summary-space dialog manager: known answers, exact serve rewards and beliefs, agreement."""

from __future__ import annotations

import numpy as np
import pytest

from assistant.dialog import scaled
from assistant.dialog.belief import OPENING, update
from assistant.dialog.manager import DialogManager
from assistant.dialog.policy import compute_policy
from assistant.dialog.pomdp import TYPED, ActionKind, DialogModel, ObservationParams, build_model
from assistant.dialog.scaled_model import RoomServe, ScaledModel, build_scaled, of_model
from assistant.dialog.scaled_model import update as scaled_update
from speech.protocols import Observation, ObservationKind, Vocabulary

from .conftest import PN, prior, requests, td

PERFECT = ObservationParams(value_accuracy=1.0, value_unknown=0.0, confirm_accuracy=1.0,
                            confirm_unknown=0.0)


def _two_rooms(right: float = 100.0, wrong: float = -100.0, ask_cost: float = 1.0,
               confirm_cost: float = 1.5) -> ScaledModel:
    """One item, one person, two rooms: only the room is in doubt."""
    vocab = Vocabulary(items=("coke",), rooms=("room1", "room2"), persons=("bob",))
    serve = RoomServe(np.array([0, 1]), np.array([right, right]),
                      np.full((2, 2), wrong))
    return build_scaled(vocab, [0.5, 0.5], serve, PERFECT, ask_cost=ask_cost,
                        confirm_cost=confirm_cost)


def test_known_answer_a_perfect_channel_asks_the_room_once_then_serves() -> None:
    space = _two_rooms()
    policy = scaled.solve(space, space)
    # serving now is worth 0 (half right, half wrong); one question (cost 1) makes it certain:
    # Q(ask room) = -1 + 100 = 99 beats Q(confirm room) = -1.5 + 100 and serving
    q = scaled._interp(policy.plan, np.array([space.max_turns]), np.array([[1.0, 0.5, 1.0]]),
                       np.array([0]))
    assert q[0, 1] == pytest.approx(99.0)
    assert q[0, 4] == pytest.approx(98.5)
    action, truncated = policy.act(space.prior, 0)
    assert space.actions[action].kind is ActionKind.ASK and space.actions[action].slot == "room"
    assert not truncated
    b = policy.update(space.prior, action, Observation(ObservationKind.VALUES, {"room": "room2"}))
    assert b[1] == pytest.approx(1.0)
    action, _ = policy.act(b, 1)
    assert action == space.serve_index(1)


def test_known_answer_a_slot_that_is_rarely_heard_is_confirmed_not_asked() -> None:
    """The plan uses each slot's own unknown rate, as the belief update and the flat model do:
    a general question that hears the room one time in twenty costs about 20 to answer, so
    the plan confirms the room instead (1.5). On the pooled rate (0) it would ask."""
    import dataclasses

    space = _two_rooms()
    deaf = dataclasses.replace(space, params=dataclasses.replace(
        PERFECT, slot_unknown=(("room", 0.95),)))
    for model, kind in ((space, ActionKind.ASK), (deaf, ActionKind.CONFIRM)):
        action, _ = scaled.solve(model, model).act(model.prior, 0)
        assert model.actions[action].kind is kind and model.actions[action].slot == "room"


def test_known_answer_questions_dearer_than_a_wrong_serve_serve_at_once() -> None:
    space = _two_rooms(right=10.0, wrong=0.0, ask_cost=20.0, confirm_cost=20.0)
    policy = scaled.solve(space, space)
    action, _ = policy.act(space.prior, 0)
    assert space.actions[action].kind is ActionKind.SERVE


def test_the_turn_limit_serves_the_most_likely_request() -> None:
    space = _two_rooms()
    action, truncated = scaled.solve(space, space).act(np.array([0.3, 0.7]), space.max_turns)
    assert truncated and action == space.serve_index(1)


@pytest.fixture(scope="module")
def office_model() -> DialogModel:
    extra = np.where(np.eye(30, dtype=bool), 0.0, -40.0)
    return build_model(requests(), prior(), td(PN), TYPED, serve_extra=extra)


@pytest.fixture(scope="module")
def office_scaled(office_model: DialogModel) -> scaled.ScaledPolicy[DialogModel]:
    return scaled.solve(office_model, of_model(office_model))


def test_serve_rewards_by_room_are_the_flat_rewards(office_model: DialogModel) -> None:
    serve = of_model(office_model).serve
    rng = np.random.default_rng(3)
    beliefs = rng.dirichlet(np.ones(office_model.n), size=5)
    flat = beliefs @ office_model.reward[office_model.serve_index(0):].T     # [m, n]
    for j in (0, 7, 29):
        assert serve.expected(beliefs[0], j) == pytest.approx(flat[0, j])
    best, value = serve.best_batch(beliefs)
    np.testing.assert_array_equal(best, np.argmax(flat, axis=1))
    np.testing.assert_allclose(value, flat.max(axis=1))


@pytest.mark.parametrize("obs", [
    Observation(ObservationKind.VALUES, {"item": "coke", "room": "room3"}),
    Observation(ObservationKind.YES), Observation(ObservationKind.NO),
    Observation(ObservationKind.UNKNOWN), Observation(ObservationKind.VALUES, {}),
])
@pytest.mark.parametrize("action", [OPENING, 0, 1, 5, 12])
def test_the_belief_update_is_the_flat_models(office_model: DialogModel, action: int,
                                              obs: Observation,
                                              office_scaled: scaled.ScaledPolicy[DialogModel]
                                              ) -> None:
    b = np.random.default_rng(1).dirichlet(np.ones(office_model.n))
    policy = office_scaled
    np.testing.assert_allclose(policy.update(b, action, obs), update(b, action, obs,
                                                                     office_model))


def test_summary_dynamics_are_stochastic_and_deterministic_by_seed() -> None:
    grid = scaled.slot_grid(5)
    a1, c1 = scaled.sampled_matrices(grid, np.full(5, 0.2), 0.7, 0.1, 0.85, 0.05,
                                     np.random.default_rng(0), dialogs=200)
    a2, _ = scaled.sampled_matrices(grid, np.full(5, 0.2), 0.7, 0.1, 0.85, 0.05,
                                    np.random.default_rng(0), dialogs=200)
    np.testing.assert_allclose(a1.sum(axis=1), 1.0)
    np.testing.assert_allclose(c1.sum(axis=1), 1.0)
    np.testing.assert_array_equal(a1, a2)
    np.testing.assert_allclose(scaled.ask_matrix(grid, 5, 0.7, 0.1).sum(axis=1), 1.0)


def test_rooms_beyond_the_profile_limit_share_profiles_by_their_gains() -> None:
    n_rooms = 12
    vocab = Vocabulary(items=("coke",), rooms=tuple(f"room{k}" for k in range(n_rooms)),
                       persons=("bob",))
    right = np.linspace(50, 150, n_rooms)
    # rooms 0-5 lose 100 on a wrong serve, rooms 6-11 lose 300: two kinds of gains
    loss = np.where(np.arange(n_rooms) < 6, 100.0, 300.0)
    serve = RoomServe(np.arange(n_rooms), right, np.broadcast_to(right - loss, (n_rooms, n_rooms)))
    space = build_scaled(vocab, np.ones(n_rooms), serve, TYPED)
    prof = scaled.serve_profiles(space, limit=4)
    assert prof.rewards.shape[0] <= 4
    assert set(prof.of_room[:6]).isdisjoint(prof.of_room[6:])  # grouped by gains, not level
    # each room keeps its own level: the profile shifted by the offset is the room's right
    np.testing.assert_allclose(prof.rewards[prof.of_room, 0] + prof.offset, right)


def test_flat_and_scaled_agree_on_the_obvious_cases(
        office_model: DialogModel, office_scaled: scaled.ScaledPolicy[DialogModel]) -> None:
    flat = compute_policy(office_model, np.random.default_rng(0), n_points=120,
                          refine_points=120, probe_points=0, partial_openings=True)
    summary = office_scaled
    named = Observation(ObservationKind.VALUES,
                        {"item": "soda", "room": "room2", "person": "bob"})
    j = office_model.requests.index(("soda", "room2", "bob"))
    for policy in (flat, summary):
        dm = DialogManager(policy)
        dm.start()
        served = dm.step(named)                    # a fully named request, sharp prior
        assert served.is_serve and served.request == ("soda", "room2", "bob"), policy
        assert served.index == office_model.serve_index(j)
        uniform = np.full(office_model.n, 1.0 / office_model.n)
        action, _ = policy.act(uniform, 0)         # a flat belief asks first
        assert office_model.actions[action].kind is not ActionKind.SERVE, policy


def test_one_dialog_and_a_batch_read_the_same_q_values(
        office_scaled: scaled.ScaledPolicy[DialogModel]) -> None:
    rng = np.random.default_rng(5)
    beliefs = rng.dirichlet(np.full(30, 0.3), size=20)
    top, _ = office_scaled.summary_of(beliefs)
    stage = rng.integers(1, 21, 20)
    profile = rng.integers(0, 5, 20)
    batch = scaled._interp(office_scaled.plan, stage, top, profile)
    for i in range(20):
        one = scaled._interp(office_scaled.plan, stage[i:i + 1], top[i:i + 1], profile[i:i + 1])
        np.testing.assert_allclose(one[0], batch[i], atol=1e-9)


def test_a_flat_model_too_big_for_memory_is_refused_in_one_line() -> None:
    from bus.errors import BadInputError

    reqs = [(f"i{i}", f"r{r}", f"p{p}") for i in range(5) for r in range(30) for p in range(50)]
    with pytest.raises(BadInputError, match=r"flat POMDP over 7500 requests needs 3,416 GB; "
                                            r"use --dialog scaled"):
        build_model(reqs, np.ones(7500), np.zeros((1, 1)), TYPED)


BINNED = ObservationParams(value_accuracy=0.9, value_unknown=0.1, confirm_accuracy=0.9,
                           confirm_unknown=0.05, slot_accuracy=(("room", 0.8),),
                           slot_unknown=(("room", 0.2),),
                           value_bins=((0.5, 0.8, 0.55), (0.95, 1.0, 0.99)),
                           confirm_bins=((0.5, 0.8, 0.6),))


@pytest.mark.parametrize("obs", [
    Observation(ObservationKind.VALUES, {"item": "coke", "room": "room3"}, 0.6),
    Observation(ObservationKind.VALUES, {"room": "room2"}, 0.99),
    Observation(ObservationKind.YES, confidence=0.7),
    Observation(ObservationKind.NO, confidence=0.99),
])
@pytest.mark.parametrize("action", [OPENING, 1, 5, 12])
def test_a_calibrated_channels_update_is_the_flat_models_bin_by_bin(action: int,
                                                                    obs: Observation) -> None:
    """Per-slot rates and confidence bins (a measured channel) weigh alike in both managers."""
    model = build_model(requests(), prior(), td(PN), BINNED)
    space = of_model(model)
    b = np.random.default_rng(2).dirichlet(np.ones(model.n))
    np.testing.assert_allclose(scaled_update(b, action, obs, space), update(b, action, obs, model))


@pytest.mark.parametrize("asked", ["item", "room", "person"])
def test_a_whole_request_answering_a_general_question_is_heard_as_an_opening(asked: str
                                                                             ) -> None:
    """Every slot named counts, those not asked about at the opening's accuracy."""
    model = build_model(requests(), prior(), td(PN), BINNED)
    space = of_model(model)
    ask = next(a for a, s in enumerate(model.actions)
               if s.kind is ActionKind.ASK and s.slot == asked)
    whole = Observation(ObservationKind.VALUES,
                        {"item": "soda", "room": "room4", "person": "john"}, 0.6)
    b = np.random.default_rng(4).dirichlet(np.ones(model.n))
    opening = update(b, OPENING, whole, model)
    np.testing.assert_allclose(update(b, ask, whole, model), opening)
    np.testing.assert_allclose(scaled_update(b, ask, whole, space), opening)
    clear = Observation(ObservationKind.VALUES, dict(whole.slots), 0.99)
    post = scaled_update(model.prior, ask, clear, space)
    assert model.requests[int(np.argmax(post))] == ("soda", "room4", "john")

"""Known-answer problems for the point-based solver."""

import numpy as np
import pytest

from assistant.dialog.finite import horizon_bound, pbvi_horizon
from assistant.dialog.policy import compute_policy, opening_beliefs
from assistant.dialog.pomdp import ActionKind, ObservationParams, build_model
from assistant.dialog.solver import Pomdp, sample_beliefs, solve
from experiments.simulate import run_dialogs

LISTEN, OPEN_LEFT, OPEN_RIGHT = 0, 1, 2
HEAR_LEFT, HEAR_RIGHT, NONE = 0, 1, 2


def tiger(accuracy: float = 0.85, gamma: float = 0.95) -> Pomdp:
    """Tiger behind the left (0) or right (1) door; opening a door ends the episode (state 2)."""
    t = np.zeros((3, 3, 3))
    t[LISTEN] = np.eye(3)
    t[OPEN_LEFT, :, 2] = t[OPEN_RIGHT, :, 2] = 1.0
    o = np.zeros((3, 3, 3))
    o[LISTEN, 0] = [accuracy, 1 - accuracy, 0]
    o[LISTEN, 1] = [1 - accuracy, accuracy, 0]
    o[LISTEN, 2] = [0, 0, 1]
    o[OPEN_LEFT, :, NONE] = o[OPEN_RIGHT, :, NONE] = 1.0
    r = np.array([[-1.0, -1.0, 0.0], [-100.0, 10.0, 0.0], [10.0, -100.0, 0.0]])
    mask = np.array([[True, True, False], [False, False, True], [False, False, True]])
    return Pomdp(t, o, r, gamma, np.array([False, False, True]), mask)


def _belief(d: int, accuracy: float = 0.85) -> np.ndarray:
    """Belief after hearing "left" d more times than "right"."""
    left = accuracy**d / (accuracy**d + (1 - accuracy) ** d)
    return np.array([left, 1 - left])


def test_tiger_listens_until_three_net_observations_then_opens_the_other_door():
    # Exact answer (value iteration on the count chain d = #left - #right, gamma 0.95):
    # listen while |d| <= 2, open the door away from the tiger at |d| >= 3; V(uniform) = 3.770.
    res = solve(tiger(), np.array([[0.5, 0.5]]), np.random.default_rng(0), n_points=200,
                probe_points=50)
    pol = res.policy
    assert res.converged
    for d in (-2, -1, 0, 1, 2):
        assert pol.action(_belief(d)) == LISTEN, d
    for d in (3, 4, 5):
        assert pol.action(_belief(d)) == OPEN_RIGHT, d
        assert pol.action(_belief(-d)) == OPEN_LEFT, -d
    assert pol.value(np.array([0.5, 0.5])) == pytest.approx(3.770, abs=0.02)
    assert np.isfinite(res.bound) and res.bound >= 0


def test_tiger_with_a_perfect_ear_listens_once():
    res = solve(tiger(accuracy=1.0), np.array([[0.5, 0.5]]), np.random.default_rng(1),
                n_points=50, probe_points=0)
    assert res.policy.action(np.array([0.5, 0.5])) == LISTEN
    assert res.policy.action(np.array([1.0, 0.0])) == OPEN_RIGHT
    assert res.policy.value(np.array([0.5, 0.5])) == pytest.approx(-1 + 0.95 * 10, abs=1e-6)


def test_dialog_where_the_prior_decides_the_person_never_asks_about_the_person():
    # The knowledge says the request is (almost surely) for bob, whatever the item and room:
    # asking or confirming the person cannot pay, but item and room must still be asked.
    items, rooms, persons = ("coke", "coffee", "soda"), ("room1", "room2", "room3"), ("john", "bob")
    reqs = [(i, r, p) for i in items for r in rooms for p in persons]
    prior = np.array([0.999 if p == "bob" else 0.001 for _, _, p in reqs])
    td = np.where(np.eye(len(reqs), dtype=bool), 0.8, 0.8**3)
    model = build_model(reqs, prior, td, ObservationParams(value_accuracy=0.6))
    policy = compute_policy(model, np.random.default_rng(0), n_points=150, refine_points=150,
                            probe_points=0)
    person_actions = {a for a, s in enumerate(model.actions)
                      if s.kind is not ActionKind.SERVE and s.slot == "person"}

    _, beliefs = opening_beliefs(model, 300, np.random.default_rng(5))
    assert person_actions.isdisjoint(policy.alpha.actions_batch(beliefs).tolist())

    rng = np.random.default_rng(2)
    truth = rng.choice(model.n, size=500, p=model.prior)
    batch = run_dialogs(policy, truth, rng)
    assert batch.questions.mean() > 1.0          # it does ask (about item and room)
    assert batch.correct.mean() > 0.7
    assert person_actions.isdisjoint(_actions_used(policy, model, rng))


def _actions_used(policy, model, rng):
    """Every action the policy takes along 200 simulated dialogs."""
    from assistant.dialog.belief import update
    from experiments.person import PersonChannel

    used = set()
    channel = PersonChannel.of(model)
    _, beliefs = opening_beliefs(model, 200, rng)
    truth = rng.choice(model.n, size=200, p=model.prior)
    for b, s in zip(beliefs, truth, strict=True):
        for turn in range(model.max_turns):
            a, _ = policy.act(b, turn)
            if model.actions[a].kind is ActionKind.SERVE:
                break
            used.add(a)
            o = int(channel.sample(np.array([s]), np.array([a]), rng)[0])
            b = update(b, a, o, model)
    return used


# -- finite-horizon PBVI (the dialog's solver) on the same tiger ----------------------------


def _points(pomdp):
    grid = np.array([_belief(d) for d in range(-8, 9)])
    more = sample_beliefs(pomdp, np.array([[0.5, 0.5]]), 100, np.random.default_rng(0))
    return np.vstack([grid, more])


def test_last_decision_opens_long_horizon_listens():
    pomdp = tiger()
    plan = pbvi_horizon(pomdp, _points(pomdp), horizon=20)
    # one decision left at d = 1 (b = 0.85): opening now (-6.5) beats listening and then
    # being forced to open (-1 + 0.95 * -6.5 = -7.2)
    assert plan.action(_belief(1), 1) == OPEN_RIGHT
    # many decisions left: listen until |d| = 3, as in the infinite-horizon answer
    for d in (-2, -1, 0, 1, 2):
        assert plan.action(_belief(d), 20) == LISTEN
    assert plan.action(_belief(3), 20) == OPEN_RIGHT
    assert plan.action(_belief(-3), 20) == OPEN_LEFT
    assert abs(plan.value(np.array([0.5, 0.5]), 20) - 3.770) < 0.05
    # V_0 holds only the ending actions
    assert set(plan.stages[0].actions.tolist()) == {OPEN_LEFT, OPEN_RIGHT}
    batch = plan.actions_batch(np.array([_belief(1), _belief(1)]), np.array([1, 20]))
    assert batch.tolist() == [OPEN_RIGHT, LISTEN]
    assert horizon_bound(pomdp, 0.1, 20) > 0


def test_sampled_belief_sets_keep_every_start_belief():
    # the start beliefs (the prior, the openings) must survive the subsampling; np.unique sorts
    # its rows, and keeping "the first len(starts)" of the sorted set once dropped them
    pomdp = tiger()
    starts = np.array([_belief(d) for d in (-4, -2, 0, 2, 4)])[::-1]  # not in sorted order
    for seed in range(5):
        pts = sample_beliefs(pomdp, starts, 12, np.random.default_rng(seed))
        assert len(pts) == 12
        for b in starts:
            assert np.abs(pts - b).sum(axis=1).min() < 1e-9


def test_partial_openings_cover_every_subset_of_named_slots():
    from assistant.dialog.policy import partial_opening_beliefs

    model = build_model(
        [(i, r, p) for i in ("coke", "coffee", "soda") for r in ("room1", "room2", "room5")
         for p in ("john", "bob")], np.full(18, 1 / 18), np.ones((18, 18)) * 0.5 + np.eye(18) * 0.5,
        ObservationParams(0.99, 0.01, 0.999, 0.005))
    b = partial_opening_beliefs(model)
    assert b.shape == (1 + 3 + 3 + 2 + 9 + 6 + 6 + 18, 18)  # every subset of named slots
    assert np.allclose(b.sum(axis=1), 1.0)
    assert any(np.allclose(row, model.prior) for row in b)  # nothing named: the prior


def test_probe_beliefs_are_fresh():
    pomdp = tiger()
    starts = np.array([_belief(d) for d in (-4, -2, 0, 2, 4)])
    probe = sample_beliefs(pomdp, starts, 3, np.random.default_rng(0), include_starts=False)
    assert 0 < len(probe) <= 3
    for b in starts:
        assert np.abs(probe - b).sum(axis=1).min() > 1e-9

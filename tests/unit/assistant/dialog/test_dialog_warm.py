"""Warm re-solves: the recorded cold solve is the cold solve, and a warm one is a policy of the
new model that stays close to a cold solve of it."""

from __future__ import annotations

import numpy as np
import pytest

from assistant.dialog.policy import compute_policy, partial_opening_beliefs, warm_policy
from assistant.dialog.pomdp import ActionKind, build_model
from bus.errors import BadInputError

REQUESTS = [(i, r, p) for i in ("coke", "soda") for r in ("room1", "room2", "room3")
            for p in ("bob", "john")]
N = len(REQUESTS)


def _model(success: float):  # type: ignore[no-untyped-def]
    td = np.where(np.eye(N, dtype=bool), success, 0.05)
    return build_model(REQUESTS, np.ones(N), td)


def _solve(model, record: bool):  # type: ignore[no-untyped-def]
    return compute_policy(model, np.random.default_rng(3), n_points=30, refine_points=30,
                          starts=10, probe_points=0, partial_openings=True, record_plans=record)


def test_recording_the_plans_changes_no_vector() -> None:
    model = _model(0.9)
    plain, recorded = _solve(model, False), _solve(model, True)
    assert plain.plans is None and recorded.plans is not None
    for a, b in zip(plain.plan.stages, recorded.plan.stages, strict=True):
        assert np.array_equal(a.alphas, b.alphas) and np.array_equal(a.actions, b.actions)


def test_a_warm_re_solve_is_close_to_a_cold_one_and_can_be_chained() -> None:
    before, after = _model(0.9), _model(0.85)  # a knowledge update moves T^D a little
    warm = warm_policy(after, _solve(before, True))
    cold = _solve(after, False)
    probe = np.vstack([after.prior[None, :], partial_opening_beliefs(after)])
    vw = np.array([warm.value(b) for b in probe])
    vc = np.array([cold.value(b) for b in probe])
    span = after.success_reward + after.failure_penalty  # the range of a serve's reward
    assert np.mean(np.abs(vw - vc)) < 0.03 * span, np.abs(vw - vc).max()
    for i in range(N):  # a certain belief is served at once, the right request
        assert warm.act(np.eye(N)[i], 0)[0] == after.serve_index(i)
    assert warm.model is after and len(warm.plan.stages) == len(cold.plan.stages)
    again = warm_policy(_model(0.8), warm)
    serve = {a for a, s in enumerate(after.actions) if s.kind is ActionKind.SERVE}
    assert all(int(a) in serve for a in again.plan.stages[0].actions)


def test_a_policy_without_plans_cannot_be_warmed() -> None:
    with pytest.raises(BadInputError, match="kept no plans"):
        warm_policy(_model(0.7), _solve(_model(0.9), False))


def _plan_values(pomdp, policy):  # type: ignore[no-untyped-def]
    """Each stage's vectors evaluated from scratch along the recorded plans, stage 0 up."""
    from assistant.dialog.solver import _prepare

    prep = _prepare(pomdp)
    pair_action = prep.pair_action
    values = [prep.reward[policy.plan.stages[0].actions]]
    for t in range(1, len(policy.plan.stages)):
        acts = policy.plan.stages[t].actions
        kids = policy.plans.children[t]
        rows = []
        for k, a in enumerate(acts):
            v = prep.reward[a].copy()
            for p in np.flatnonzero(pair_action == a):
                v += prep.gamma * prep.pair_matrix[p] @ values[-1][kids[k, p]]
            rows.append(v)
        values.append(np.array(rows).reshape(len(acts), -1))
    return values


def test_every_warm_vector_is_the_exact_value_of_its_recorded_plan() -> None:
    after = _model(0.8)
    warm = warm_policy(after, warm_policy(_model(0.85), _solve(_model(0.9), True)))
    for stage, exact in zip(warm.plan.stages, _plan_values(after.pomdp, warm), strict=True):
        assert np.allclose(stage.alphas, exact, atol=1e-9)


def test_a_warm_re_solve_of_an_unchanged_model_loses_no_value_anywhere() -> None:
    """No plan is cut short by pruning, so the previous plans' values all stay reachable."""
    model = _model(0.9)
    cold = _solve(model, True)
    warm = warm_policy(model, cold)
    points = cold.plans.points  # type: ignore[union-attr]
    for old, new in zip(cold.plan.stages, warm.plan.stages, strict=True):
        assert np.all(np.max(points @ new.alphas.T, axis=1)
                      >= np.max(points @ old.alphas.T, axis=1) - 1e-9)

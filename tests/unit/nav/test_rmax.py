"""R-Max known-answer tests on a corridor, refresh rules, extraction and truncation."""

from __future__ import annotations

import numpy as np
import pytest

from bus.messages import Move
from nav.mdp import value_iteration
from nav.outcomes import ACTIONS, Outcome
from nav.rmax import Refresh, RMaxAgent, RMaxConfig
from tests.fixtures.corridor import Corridor

RIGHT = ACTIONS.index(Move.RIGHT)


FREE = np.ones((1, 3), dtype=bool)


def test_corridor_learns_the_known_optimal_policy() -> None:
    env = Corridor()
    agent = RMaxAgent(FREE, (2, 0), RMaxConfig(m_known=2, replan_every=1, gamma=0.9))
    results = [agent.run_episode(env, (0, 0)) for _ in range(15)]
    assert results[-1].success and results[-1].steps == 2
    assert results[-1].total_reward == pytest.approx(98.0)
    assert agent.policy()[:2].tolist() == [RIGHT, RIGHT]
    # every pair of the two non-goal cells was tried M times (R-Max explores them all)
    assert agent.known[0, :2].all()
    c = agent.counts[0]
    # at least M samples; windows consistent with the model join it (`Refresh.drift_alpha`)
    assert c[0, RIGHT, Outcome.INTENDED.code] >= 2 and c[0, RIGHT].sum() == c[0, RIGHT, 0]
    # the planned values equal the known optimum of the corridor (V1 = 99, V0 = -1 + .9 * 99)
    agent.plan()
    v = agent.values()
    assert v[1] == pytest.approx(99.0, abs=0.05) and v[0] == pytest.approx(88.1, abs=0.05)


def test_unknown_pairs_are_optimistic_with_the_episodic_maximum() -> None:
    agent = RMaxAgent(FREE, (2, 0), RMaxConfig(rmax=100.0, gamma=0.9))
    mdp = agent.rmax_mdp()
    v, _ = value_iteration(mdp, gamma=0.9)
    # one step into s^v with reward Rmax: the episodic maximum, not Rmax / (1 - gamma)
    assert v[0] == pytest.approx(100.0) and v[1] == pytest.approx(100.0)
    assert agent.config.v_opt == 100.0


def test_outcomes_are_classified_when_the_environment_does_not_report_them() -> None:
    env = Corridor(p_intended=0.5, report_outcome=False, seed=1)
    agent = RMaxAgent(FREE, (2, 0), RMaxConfig(m_known=3))
    for _ in range(10):
        agent.run_episode(env, (0, 0))
    c = agent.counts[0]
    assert c[..., Outcome.VEER_LEFT.code].sum() == 0  # a move that did not move is a STAY
    assert c[0, RIGHT, Outcome.STAY.code] > 0  # failed moves right were seen as stays


def test_truncation_is_not_a_terminal_state() -> None:
    env = Corridor(width=4, max_steps=1)
    agent = RMaxAgent(np.ones((1, 4), dtype=bool), (3, 0), RMaxConfig(m_known=1))
    res = agent.run_episode(env, (0, 0))
    assert res.truncated and not res.terminated and not res.success
    assert agent.counts[0].sum() == 1  # the cut-off move was learned like any other
    mdp = agent.rmax_mdp()
    # terminal: the goal, the failure sink and s^v only -- never the cell the cut-off left us in
    assert mdp.terminal.nonzero()[0].tolist() == [3, 4, 5]


def test_extraction_starts_from_known_counts() -> None:
    env = Corridor()
    teacher = RMaxAgent(FREE, (2, 0), RMaxConfig(m_known=2))
    for _ in range(15):
        teacher.run_episode(env, (0, 0))
    student = RMaxAgent(FREE, (2, 0), RMaxConfig(m_known=2), prior_counts=teacher.counts[0])
    assert student.known[0, :2].all()
    res = student.run_episode(env, (0, 0))
    assert res.success and res.steps == 2  # no exploration needed
    with pytest.raises(ValueError, match="counts must be"):
        RMaxAgent(FREE, (2, 0), prior_counts=np.zeros((2, 2)))


def test_set_goal_reuses_the_learned_dynamics() -> None:
    env = Corridor()
    agent = RMaxAgent(FREE, (2, 0), RMaxConfig(m_known=1))
    for _ in range(10):
        agent.run_episode(env, (0, 0))
    agent.set_goal((0, 0))
    # the old goal's own moves are still unknown: R-Max tries them first, then goes straight
    results = [agent.run_episode(env, (2, 0)) for _ in range(3)]
    assert all(r.success for r in results)
    assert results[0].steps > 2 and results[-1].steps == 2


def test_drift_replaces_a_known_pair_when_the_world_changes() -> None:
    cfg = RMaxConfig(m_known=4, refresh=Refresh(drift_threshold=0.4, drift_window=4,
                                                drift_alpha=None))
    agent = RMaxAgent(FREE, (2, 0), cfg)
    s, a = np.array([0]), np.array([RIGHT])
    for _ in range(4):
        agent.observe(s, a, np.array([Outcome.INTENDED.code]))
    assert agent.known[0, 0, RIGHT]
    # the world changes: the move now mostly stays (e.g. a raised blocking rate)
    for o in (Outcome.STAY, Outcome.STAY, Outcome.STAY, Outcome.INTENDED):
        agent.observe(s, a, np.array([o.code]))
    p = agent.outcome_probabilities()[0, RIGHT]
    assert p[Outcome.STAY.code] == pytest.approx(0.75)
    # small fluctuations (TV 0.25 <= 0.4) keep the learned model
    for o in (Outcome.STAY, Outcome.STAY, Outcome.STAY, Outcome.STAY):
        agent.observe(s, a, np.array([o.code]))
    assert agent.outcome_probabilities()[0, RIGHT][Outcome.STAY.code] == pytest.approx(0.75)


def test_the_drift_test_ignores_chance_windows_and_catches_a_real_change() -> None:
    rng = np.random.default_rng(0)
    cfg = RMaxConfig(m_known=5)  # the defaults: TV > 0.25 and a G-test at 1e-3 on 10 samples
    agent = RMaxAgent(FREE, (2, 0), cfg)
    s, a = np.array([0]), np.array([RIGHT])
    stationary = np.array([0.66, 0.02, 0.02, 0.30, 0.0])  # a blocking area at br 0.3
    for o in rng.choice(5, size=2000, p=stationary):
        agent.observe(s, a, np.array([o]))
    assert agent.drift_refreshes == 0  # 200 windows of a stationary pair: no alarm
    changed = np.array([0.28, 0.01, 0.01, 0.63, 0.07])  # the same area at br 0.7
    for o in rng.choice(5, size=30, p=changed):
        agent.observe(s, a, np.array([o]))
    assert agent.drift_refreshes >= 1 and agent.drifted[0, 0, RIGHT]
    assert agent.outcome_probabilities()[0, RIGHT][Outcome.STAY.code] > 0.4


def test_plain_rmax_never_revisits_without_a_refresh_rule() -> None:
    cfg = RMaxConfig(m_known=2, refresh=Refresh(drift_threshold=None))
    agent = RMaxAgent(FREE, (2, 0), cfg)
    s, a = np.array([0]), np.array([RIGHT])
    for o in (Outcome.INTENDED,) * 2 + (Outcome.STAY,) * 10:
        agent.observe(s, a, np.array([o.code]))
    assert agent.outcome_probabilities()[0, RIGHT][Outcome.INTENDED.code] == 1.0


def test_stale_pairs_become_unknown_again() -> None:
    cfg = RMaxConfig(m_known=1, replan_every=1, refresh=Refresh(max_age=5))
    agent = RMaxAgent(FREE, (2, 0), cfg)
    agent.observe(np.array([0]), np.array([0]), np.array([Outcome.STAY.code]))  # (0, UP) known
    assert agent.known[0, 0, 0]
    for _ in range(6):  # only (1, LEFT) is tried meanwhile
        agent.observe(np.array([1]), np.array([2]), np.array([Outcome.INTENDED.code]))
    agent.act(np.array([0]))  # the due replan applies the staleness rule
    assert not agent.known[0, 0, 0] and agent.known[0, 1, 2]
    assert agent.counts[0, 0, 0].sum() == 0


def test_batch_agents_are_independent() -> None:
    agent = RMaxAgent(FREE, (2, 0), RMaxConfig(m_known=1), n=3)
    agent.observe(np.array([0, 0, 0]), np.array([RIGHT, 0, 0]),
                  np.array([Outcome.INTENDED.code, -1, Outcome.STAY.code]),
                  active=np.array([True, True, False]))
    k = agent.known
    assert k[0, 0, RIGHT] and not k[1].any() and not k[2].any()

"""Known-answer tests of the grid MDP, value iteration and navigation success."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from bus.messages import Move
from nav.mdp import GridMDP, TaskObjective, q_values, success_probability, value_iteration
from nav.outcomes import ACTIONS, OUTCOMES, GridGeometry, Outcome, target

RIGHT = ACTIONS.index(Move.RIGHT)
CORRIDOR = np.ones((1, 3), dtype=bool)  # cells (0,0) (1,0) (2,0)


def _probs(n: int, **p: float) -> np.ndarray:
    row = np.zeros(len(OUTCOMES))
    for name, value in p.items():
        row[Outcome[name.upper()].code] = value
    return np.tile(row, (n, 1))


def test_outcome_geometry() -> None:
    free = np.ones((3, 3), dtype=bool)
    free[2, 1] = False  # a wall above the centre
    c = (1, 1)
    assert target(free, c, Move.UP, Outcome.INTENDED) == (1, 1)  # bump
    assert target(free, c, Move.UP, Outcome.VEER_LEFT) == (0, 1)
    assert target(free, c, Move.UP, Outcome.VEER_RIGHT) == (2, 1)
    assert target(free, c, Move.RIGHT, Outcome.VEER_LEFT) == (1, 1)  # left of east is north
    assert target(free, c, Move.RIGHT, Outcome.VEER_RIGHT) == (1, 0)
    assert target(free, c, Move.DOWN, Outcome.STAY) == c
    assert target(free, c, Move.DOWN, Outcome.TRAPPED) is None
    g = GridGeometry.from_free(free)
    assert g.n_cells == 8 and g.fail == 8
    s = g.state(c)
    for a, move in enumerate(ACTIONS):
        for o, outcome in enumerate(OUTCOMES):
            t = target(free, c, move, outcome)
            assert g.next_state[s, a, o] == (g.fail if t is None else g.state(t))
    assert g.classify(s, ACTIONS.index(Move.UP), s) is Outcome.STAY  # a bump is a stay
    assert g.classify(s, ACTIONS.index(Move.UP), g.state((0, 1))) is Outcome.VEER_LEFT
    with pytest.raises(ValueError, match="not a free cell"):
        g.state((1, 2))
    assert [o.value for o in OUTCOMES] == ["intended", "veer_left", "veer_right", "stay",
                                           "trapped"]


def test_corridor_deterministic_known_values() -> None:
    g = GridGeometry.from_free(CORRIDOR)
    mdp = GridMDP.from_outcomes(g, _probs(3, intended=1.0), goal=(2, 0))
    v, pi = value_iteration(mdp, gamma=0.9, tol=1e-9)
    assert v[g.state((1, 0))] == pytest.approx(99.0)
    assert v[g.state((0, 0))] == pytest.approx(-1 + 0.9 * 99.0)
    assert v[g.state((2, 0))] == 0.0 and v[g.fail] == 0.0
    assert pi[g.state((0, 0))] == RIGHT and pi[g.state((1, 0))] == RIGHT


def test_corridor_stochastic_known_values() -> None:
    g = GridGeometry.from_free(CORRIDOR)
    mdp = GridMDP.from_outcomes(g, _probs(3, intended=0.8, stay=0.2), goal=(2, 0))
    gamma = 0.95
    v, pi = value_iteration(mdp, gamma=gamma, tol=1e-10)
    v1 = 79.0 / (1 - 0.2 * gamma)  # V1 = -1 + .8*100 + gamma*.2*V1
    v0 = (-1 + gamma * 0.8 * v1) / (1 - 0.2 * gamma)
    assert v[g.state((1, 0))] == pytest.approx(v1)
    assert v[g.state((0, 0))] == pytest.approx(v0)
    assert pi[:2].tolist() == [RIGHT, RIGHT]


def test_value_iteration_matches_brute_force_on_a_tiny_mdp() -> None:
    free = np.ones((2, 2), dtype=bool)
    free[1, 1] = False  # an L of three cells: (0,0) (1,0) (0,1)
    g = GridGeometry.from_free(free)
    rng = np.random.default_rng(3)
    p = rng.dirichlet(np.ones(len(OUTCOMES)) * 2, size=(g.n_cells, len(ACTIONS)))
    mdp = GridMDP.from_outcomes(g, p, goal=(1, 0))
    gamma = 0.9
    v, pi = value_iteration(mdp, gamma=gamma, tol=1e-10)
    best = None
    for pol in itertools.product(range(len(ACTIONS)), repeat=mdp.n_states):
        pol_arr = np.array(pol)
        nxt, pr = mdp.transition_matrix(pol_arr)
        t = np.zeros((mdp.n_states, mdp.n_states))
        np.add.at(t, (np.repeat(np.arange(mdp.n_states), pr.shape[1]), nxt.ravel()), pr.ravel())
        t[mdp.terminal] = 0.0
        r = mdp.reward[np.arange(mdp.n_states), pol_arr]
        vp = np.linalg.solve(np.eye(mdp.n_states) - gamma * t, r)
        if best is None or (vp >= best - 1e-9).all():
            best = vp
    assert best is not None
    np.testing.assert_allclose(v, best, atol=1e-6)
    q = q_values(mdp, v, gamma)
    np.testing.assert_allclose(q.max(axis=1), v, atol=1e-6)
    assert (q[np.arange(mdp.n_states), pi] >= q.max(axis=1) - 1e-9).all()


def test_rewards_and_with_goal() -> None:
    g = GridGeometry.from_free(CORRIDOR)
    mdp = GridMDP.from_outcomes(g, _probs(3, intended=0.5, trapped=0.5), goal=(2, 0))
    s1 = g.state((1, 0))
    assert mdp.reward[s1, RIGHT] == pytest.approx(-1 + 0.5 * 100 - 0.5 * 100)
    assert mdp.reward[s1, ACTIONS.index(Move.LEFT)] == pytest.approx(-1 - 50)
    other = mdp.with_goal((0, 0))
    assert other.terminal[g.state((0, 0))] and not other.terminal[g.state((2, 0))]
    free_model = mdp.with_goal(None)
    assert free_model.terminal.sum() == 1  # only the failure sink
    with pytest.raises(ValueError, match="sum to 1"):
        GridMDP.from_outcomes(g, _probs(3, intended=0.5), goal=(2, 0))


def test_success_probability_known_answers() -> None:
    g = GridGeometry.from_free(CORRIDOR)
    right = np.full(4, RIGHT)
    half = GridMDP.from_outcomes(g, _probs(3, intended=0.5, stay=0.5), goal=(2, 0))
    # two successes needed: P = 1 - P(0 or 1 success in H tries)
    for h in (1, 2, 3, 6):
        expect = 1 - 0.5**h - h * 0.5**h
        assert success_probability(half, right, (0, 0), (2, 0), h) == pytest.approx(expect)
    trap = GridMDP.from_outcomes(g, _probs(3, intended=0.8, trapped=0.2), goal=(2, 0))
    assert success_probability(trap, right, (0, 0), (2, 0), 10) == pytest.approx(0.64)
    assert success_probability(trap, right, (0, 0), (1, 0), 10) == pytest.approx(0.8)
    assert success_probability(trap, right, (2, 0), (2, 0), 0) == 1.0


def test_a_larger_stake_buys_the_safe_detour() -> None:
    """Known answer: 4 moves through three cells that trap 0.5 % of moves, or 8 safe moves.

    Undiscounted, the short way is worth R(2 * 0.995^3 - 1) - 4 and the detour R - 8: at
    R = 100 (the task's reward) 93.0 against 92, at R = 180 (a delivery's stake) 170.6
    against 172.
    """
    free = np.ones((3, 5), dtype=bool)
    free[1, 1:4] = False  # a block between the bottom row (short) and the top row (detour)
    g = GridGeometry.from_free(free)
    probs = _probs(g.n_cells, intended=1.0)
    for x in (1, 2, 3):
        probs[g.state((x, 0))] = _probs(1, intended=0.995, trapped=0.005)[0]
    mdp = GridMDP.from_outcomes(g, probs, goal=(4, 0))
    start = g.state((0, 0))
    assert ACTIONS[int(TaskObjective(100.0, 0.99).policy(mdp)[start])] is Move.RIGHT
    assert ACTIONS[int(TaskObjective(180.0, 0.999).policy(mdp)[start])] is Move.UP
    staked = mdp.with_rmax(180.0)
    assert staked.goal == mdp.goal and staked.rmax == 180.0
    s3 = g.state((3, 0))
    assert staked.reward[s3, RIGHT] == pytest.approx(-1 + 0.995 * 180 - 0.005 * 180)

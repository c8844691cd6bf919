"""R-Max invariants over random grids and counts: unknown pairs stay optimistic, and the batched
planner agrees with plain value iteration of the paper's explicit s^v construction."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from nav.mdp import value_iteration
from nav.outcomes import N_ACTIONS, N_OUTCOMES, GridGeometry
from nav.rmax import RMaxAgent, RMaxConfig


@st.composite
def problems(draw):
    h = draw(st.integers(1, 3))
    w = draw(st.integers(2, 4))
    free = np.array(draw(st.lists(st.booleans(), min_size=h * w, max_size=h * w))).reshape(h, w)
    free.flat[0] = True
    free.flat[-1] = True
    g = GridGeometry.from_free(free)
    s = g.n_cells
    counts = np.array(draw(st.lists(st.integers(0, 3), min_size=s * N_ACTIONS * N_OUTCOMES,
                                    max_size=s * N_ACTIONS * N_OUTCOMES)))
    counts = counts.reshape(s, N_ACTIONS, N_OUTCOMES)
    m = draw(st.integers(1, 6))
    goal = g.cell(draw(st.integers(0, s - 1)))
    return free, counts, m, goal


@settings(max_examples=40, deadline=None)
@given(problems())
def test_unknown_pairs_stay_optimistic(problem) -> None:
    free, counts, m, goal = problem
    cfg = RMaxConfig(m_known=m, gamma=0.9, tol=1e-7, rmax=100.0)
    agent = RMaxAgent(free, goal, cfg, prior_counts=counts)
    known = agent.known[0]
    np.testing.assert_array_equal(known, counts.sum(-1) >= m)
    mdp = agent.rmax_mdp()
    s = agent.geometry.n_cells
    sv = s + 1
    g_state = agent.geometry.state(goal)
    for state in range(s):
        for a in range(N_ACTIONS):
            if state != g_state and not known[state, a]:
                assert mdp.prob[state, a, 0] == 1.0 and mdp.next_idx[state, a, 0] == sv
                assert mdp.reward[state, a] == cfg.v_opt
    v, _ = value_iteration(mdp, gamma=cfg.gamma, tol=1e-9)
    assert (v <= cfg.v_opt + 1e-9).all()
    has_unknown = (~known).any(axis=1)
    has_unknown[g_state] = False
    np.testing.assert_allclose(v[:s][has_unknown], cfg.v_opt)
    # the batched planner reaches the same values, and acts on an unknown pair when it can
    agent.plan()
    np.testing.assert_allclose(agent.values(), v[:s], atol=1e-3)
    states = np.nonzero(has_unknown)[0]
    for state in states:
        a = agent.act(np.array([state]))[0]
        assert not known[state, a]

"""R-Max learns navigation success rates from physical moves in the pybullet world.

The walkers block a move from a blocking-area cell with probability br (sim_world.walkers), so the
learned probability that such a move goes as intended must agree with 1 - br; moves in open space
always succeed physically. Stated tolerance: the pooled estimate over the area's (cell, move)
pairs is within 2.5 binomial standard errors of 1 - br (about 0.2 for the small default run,
0.1 for the slow one), and open-space moves succeed at least 95 % of the time.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from nav.navigator import NavStack, PhysicalNavEnvironment
from nav.outcomes import Outcome
from nav.rmax import Refresh, RMaxAgent, RMaxConfig
from sim_world.world import OfficeWorld
from tests.fixtures.maps import corridor_map

pytestmark = pytest.mark.sim


def _learn(length: int, br: float, m_known: int, episodes: int, seed: int
           ) -> tuple[int, int, int, int, dict[str, list[int]]]:
    office = corridor_map(length, 1, br)
    goal = office.rooms["room1"].anchor
    with OfficeWorld(office, np.random.default_rng(seed)) as world:
        stack = NavStack(office.free, office.cell_size, office.shop.anchor)
        env = PhysicalNavEnvironment(world, stack)
        # Plain R-Max (no drift refresh): the learned model of a pair is its first M samples,
        # an unbiased estimate of the physical outcome distribution.
        agent = RMaxAgent(office.free, goal, RMaxConfig(
            m_known=m_known, replan_every=5, refresh=Refresh(drift_threshold=None)))
        for _ in range(episodes):
            agent.run_episode(env, office.shop.anchor, max_steps=300)
        draws = {k: list(v) for k, v in world.walkers.draws.items()}
    counts = agent.counts[0]
    g = agent.geometry
    area = office.blocking_areas[0].cells
    ok_in = n_in = ok_open = n_open = 0
    for s in range(g.n_cells):
        for a in range(4):
            if g.next_state[s, a, Outcome.INTENDED.code] == s:
                continue  # a move into a wall
            n = int(counts[s, a].sum())
            ok = int(counts[s, a, Outcome.INTENDED.code])
            if g.cell(s) in area:
                ok_in, n_in = ok_in + ok, n_in + n
            else:
                ok_open, n_open = ok_open + ok, n_open + n
    return ok_in, n_in, ok_open, n_open, draws


def _check(length: int, br: float, m_known: int, episodes: int, seed: int) -> None:
    ok_in, n_in, ok_open, n_open, draws = _learn(length, br, m_known, episodes, seed)
    assert n_in >= 4 * m_known, (n_in, draws)
    rate = ok_in / n_in
    tolerance = 2.5 * math.sqrt(br * (1.0 - br) / n_in)
    assert abs(rate - (1.0 - br)) <= tolerance, (rate, 1.0 - br, tolerance, n_in, draws)
    assert n_open > 0
    assert ok_open / n_open >= 0.95


def test_rmax_learns_blocking_rate_small() -> None:
    _check(length=6, br=0.3, m_known=3, episodes=2, seed=11)


@pytest.mark.slow
def test_rmax_learns_blocking_rate_large() -> None:
    _check(length=10, br=0.3, m_known=8, episodes=4, seed=12)

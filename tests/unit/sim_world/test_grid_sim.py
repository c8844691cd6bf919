"""The grid simulator: seeded, the right outcome frequencies, rewards, truncation, batches."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from bus.errors import MapError
from bus.messages import Move
from nav.outcomes import OUTCOMES
from nav.protocols import BatchNavEnvironment, BatchNavStep, NavEnvironment, NavStep
from sim_world.grid_sim import MOVES, OUTCOME_NAMES, GridSimulator, outcome_table
from sim_world.office_map import load_map


@pytest.fixture(scope="module")
def office():
    return load_map()


def test_fits_the_nav_protocols_and_codes(office) -> None:
    sim = GridSimulator(office, {"time": "noon"}, np.random.default_rng(0))
    assert isinstance(sim, NavEnvironment) and isinstance(sim, BatchNavEnvironment)
    sim.reset(office.shop.anchor, office.rooms["room4"].anchor)
    assert isinstance(sim.step(Move.UP), NavStep)
    sim.reset_batch(office.shop.anchor, office.rooms["room4"].anchor, 2)
    assert isinstance(sim.step_batch(np.zeros(2, dtype=int)), BatchNavStep)
    assert tuple(o.value for o in OUTCOMES) == OUTCOME_NAMES
    assert [m.value for m in MOVES] == ["up", "down", "left", "right"]


def test_outcome_table_follows_the_dynamics(office) -> None:
    t = outcome_table(office, {"time": "morning"})
    np.testing.assert_allclose(t.sum(-1), 1.0)
    dyn = office.dynamics
    ex, ey = next(iter(office.areas["elevator"]))
    assert t[ey, ex, 0] == pytest.approx(dyn.success_in("elevator", {"time": "morning"}))
    assert t[ey, ex, 0] < outcome_table(office, {"time": "afternoon"})[ey, ex, 0]
    bx, by = next(iter(office.blocking_area("ba1").cells))
    br = office.blocking_area("ba1").blocking_rate
    assert t[by, bx, 4] == pytest.approx(br * dyn.trap)
    sx, sy = office.shop.anchor
    assert t[sy, sx, 4] == 0.0
    with pytest.raises(MapError, match="unknown factor value time='midnight'"):
        outcome_table(office, {"time": "midnight"})


def test_same_seed_same_episode(office) -> None:
    def run(seed: int) -> list:
        sim = GridSimulator(office, {"time": "noon"}, np.random.default_rng(seed))
        sim.reset(office.shop.anchor, office.rooms["room1"].anchor)
        rng = np.random.default_rng(99)
        out = []
        for _ in range(60):
            step = sim.step(MOVES[int(rng.integers(4))])
            out.append(step)
            if step.terminated or step.truncated:
                break
        return out

    assert run(1) == run(1)
    assert run(1) != run(2)


def test_batch_outcome_frequencies_match_the_table(office) -> None:
    ba = office.blocking_area("ba4")
    start = sorted(ba.cells)[len(ba.cells) // 2]
    sim = GridSimulator(office.with_blocking_rate(0.5), {}, np.random.default_rng(5))
    n = 20000
    sim.reset_batch(start, office.shop.anchor, n)
    res = sim.step_batch(np.zeros(n, dtype=int))
    freq = np.bincount(res.outcome, minlength=5) / n
    expect = outcome_table(office.with_blocking_rate(0.5))[start[1], start[0]]
    np.testing.assert_allclose(freq, expect, atol=0.015)
    assert res.terminated.sum() == (res.outcome == 4).sum()  # only traps end it here
    np.testing.assert_allclose(res.reward[res.outcome == 4], -101.0)


def test_single_step_frequencies_match_the_table(office) -> None:
    ba = office.blocking_area("ba1")
    start = sorted(ba.cells)[0]
    sim = GridSimulator(office.with_blocking_rate(0.5), {}, np.random.default_rng(6))
    counts = dict.fromkeys(OUTCOME_NAMES, 0)
    blocked = 0
    for _ in range(4000):
        sim.reset(start, office.shop.anchor)
        step = sim.step(Move.RIGHT)
        counts[step.outcome] += 1
        blocked += step.blocked
    expect = outcome_table(office.with_blocking_rate(0.5))[start[1], start[0]]
    freq = np.array([counts[o] for o in OUTCOME_NAMES]) / 4000
    np.testing.assert_allclose(freq, expect, atol=0.03)
    assert blocked / 4000 == pytest.approx(0.5, abs=0.04)


def test_rewards_goal_walls_and_truncation(office) -> None:
    sure = dataclasses.replace(
        office, dynamics=dataclasses.replace(office.dynamics, success=1.0, area_success={}))
    sim = GridSimulator(sure, {}, np.random.default_rng(0), max_steps=3)
    shop = sure.shop.anchor  # (8, 8): the door is above it
    sim.reset(shop, (shop[0], shop[1] + 2))
    s1 = sim.step(Move.UP)
    assert (s1.cell, s1.reward, s1.terminated, s1.truncated) == ((8, 9), -1.0, False, False)
    s2 = sim.step(Move.UP)
    assert (s2.cell, s2.reward, s2.terminated, s2.truncated) == ((8, 10), 99.0, True, False)
    with pytest.raises(RuntimeError, match="reset"):
        sim.step(Move.UP)
    sim.reset((1, 1), (5, 5))
    bump = sim.step(Move.DOWN)  # (1, 0) is the outer wall
    assert bump.cell == (1, 1) and bump.outcome == "intended"
    sim.step(Move.UP)
    last = sim.step(Move.UP)
    assert last.truncated and not last.terminated and last.reward == -101.0
    with pytest.raises(MapError, match="not a free cell"):
        sim.reset((0, 0), (5, 5))


def test_batch_truncates_and_freezes_ended_episodes(office) -> None:
    sim = GridSimulator(office, {}, np.random.default_rng(1), max_steps=2)
    cells = sim.reset_batch((1, 1), (5, 5), 4)
    assert cells.shape == (4, 2)
    sim.step_batch(np.zeros(4, dtype=int))
    res = sim.step_batch(np.zeros(4, dtype=int))
    assert res.truncated.all() and not res.terminated.any()
    again = sim.step_batch(np.zeros(4, dtype=int))
    assert (again.outcome == -1).all() and (again.reward == 0).all()
    np.testing.assert_array_equal(again.cells, res.cells)
    assert not sim.batch_active.any()
    with pytest.raises(ValueError, match="shape"):
        sim.step_batch(np.zeros(3, dtype=int))

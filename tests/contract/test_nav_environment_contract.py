"""Conformance suite every navigation environment passes: grid simulator, pybullet world, fake.

`nav.protocols` documents the contract R-Max learns against: `reset` returns the start cell; a
step reports the free cell the robot is in, a reward of ``-step_cost`` (plus ``+rmax`` on
reaching the goal), an outcome value or None; reaching the goal terminates the episode, a step
limit truncates it and the two are never confused. The simulators run on the same walled
corridor with a deterministic world (no blocking, every move as intended), the R-Max tests'
fake (`tests.fixtures.corridor`) on its own corridor with every move as intended, so each case
knows where every move ends. The pybullet case is marked ``sim``.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import pytest

from bus.messages import Move
from nav.navigator import NavStack, PhysicalNavEnvironment
from nav.outcomes import ACTIONS, OUTCOMES, Outcome
from nav.protocols import BatchNavEnvironment, NavEnvironment
from sim_world.grid_sim import GridSimulator
from sim_world.office_map import OfficeMap
from sim_world.world import OfficeWorld
from tests.fixtures.corridor import Corridor
from tests.fixtures.maps import corridor_map

LENGTH = 4
STEP_COST = 1.0
RMAX = 100.0
OUTCOME_VALUES = {o.value for o in OUTCOMES}
Cell = tuple[int, int]


@dataclass
class Case:
    env: NavEnvironment
    free: np.ndarray
    """bool [height, width]: the cells a step may report."""
    start: Cell
    goal: Cell
    """`LENGTH` - 1 moves right of `start`, along a free row."""
    step_limit: int | None
    """The environment's own step limit (None: it never truncates; the learner cuts episodes)."""


def _office() -> OfficeMap:
    return corridor_map(LENGTH, 1, 0.0, success=1.0, veer=0.0)


def _ends(office: OfficeMap) -> tuple[Cell, Cell]:
    return office.shop.anchor, office.rooms["room1"].anchor


def _grid() -> Iterator[Case]:
    office = _office()
    yield Case(GridSimulator(office, {}, np.random.default_rng(0), max_steps=6,
                             step_cost=STEP_COST, rmax=RMAX), office.free, *_ends(office), 6)


def _physical() -> Iterator[Case]:
    office = _office()
    with OfficeWorld(office, np.random.default_rng(0)) as world:
        stack = NavStack(office.free, office.cell_size, office.shop.anchor)
        yield Case(PhysicalNavEnvironment(world, stack, step_cost=STEP_COST, rmax=RMAX),
                   office.free, *_ends(office), None)


def _fake() -> Iterator[Case]:
    yield Case(Corridor(width=LENGTH, max_steps=6), np.ones((1, LENGTH), dtype=bool), (0, 0),
               (LENGTH - 1, 0), 6)


@pytest.fixture(scope="module", params=[
    pytest.param(_grid, id="grid"),
    pytest.param(_physical, id="pybullet", marks=pytest.mark.sim),
    pytest.param(_fake, id="fake"),
])
def case(request: pytest.FixtureRequest) -> Iterator[Case]:
    yield from request.param()


def test_it_is_a_nav_environment(case: Case) -> None:
    assert isinstance(case.env, NavEnvironment)


def test_reset_returns_the_start(case: Case) -> None:
    start, goal = case.start, case.goal
    assert case.env.reset(start, goal) == start
    other = (start[0] + 1, start[1])
    assert case.env.reset(other, goal) == other


def test_a_step_reports_a_free_cell_its_cost_and_its_outcome(case: Case) -> None:
    start, goal = case.start, case.goal
    case.env.reset(start, goal)
    step = case.env.step(Move.RIGHT)
    x, y = step.cell
    height, width = case.free.shape
    assert 0 <= x < width and 0 <= y < height and case.free[y, x]
    assert step.cell == (start[0] + 1, start[1])  # the world is deterministic
    assert step.reward == -STEP_COST
    assert (step.terminated, step.truncated) == (False, False)
    assert step.outcome is None or step.outcome in OUTCOME_VALUES
    if step.outcome is not None:
        assert step.outcome == Outcome.INTENDED.value


def test_reaching_the_goal_terminates_with_the_goal_bonus(case: Case) -> None:
    start, goal = case.start, case.goal
    case.env.reset(start, goal)
    steps = [case.env.step(Move.RIGHT) for _ in range(goal[0] - start[0])]
    assert [s.cell for s in steps] == [(x, start[1]) for x in range(start[0] + 1, goal[0] + 1)]
    assert [s.terminated for s in steps] == [False] * (len(steps) - 1) + [True]
    assert not any(s.truncated for s in steps)
    assert steps[-1].reward == -STEP_COST + RMAX


def test_reset_starts_a_new_episode_from_the_start(case: Case) -> None:
    start, goal = case.start, case.goal
    case.env.reset(start, goal)
    for _ in range(goal[0] - start[0]):
        case.env.step(Move.RIGHT)
    assert case.env.reset(start, goal) == start
    assert case.env.step(Move.RIGHT).cell == (start[0] + 1, start[1])


def test_the_step_limit_truncates_and_does_not_terminate(case: Case) -> None:
    if case.step_limit is None:
        pytest.skip("this environment has no step limit of its own")
    start, goal = case.start, case.goal
    case.env.reset(start, goal)
    moves = [Move.RIGHT, Move.LEFT] * case.step_limit
    steps = [case.env.step(m) for m in moves[:case.step_limit]]
    assert [s.truncated for s in steps] == [False] * (case.step_limit - 1) + [True]
    assert not any(s.terminated for s in steps)
    assert steps[-1].reward == -STEP_COST - RMAX  # a cut-off costs rmax, like a trap


# -- the batch protocol: only the grid simulator implements it -----------------------------------

BATCH_ENVIRONMENTS = [pytest.param(lambda: GridSimulator(_office(), {}, np.random.default_rng(0),
                                                         max_steps=3), id="grid")]
RIGHT = ACTIONS.index(Move.RIGHT)
LEFT = ACTIONS.index(Move.LEFT)


@pytest.mark.parametrize("make", BATCH_ENVIRONMENTS)
def test_reset_batch_returns_n_start_cells(make) -> None:  # type: ignore[no-untyped-def]
    env = make()
    assert isinstance(env, BatchNavEnvironment)
    start, goal = (1, 1), (LENGTH, 1)
    cells = env.reset_batch(start, goal, 5)
    assert cells.shape == (5, 2)
    assert (cells == np.array(start)).all()


@pytest.mark.parametrize("make", BATCH_ENVIRONMENTS)
def test_batch_steps_end_episodes_apart_and_ignore_ended_ones(make) -> None:  # type: ignore[no-untyped-def]
    env = make()
    start, goal = (1, 1), (3, 1)  # two moves right reach the goal; the limit is 3
    env.reset_batch(start, goal, 2)
    # episode 0 walks to the goal; episode 1 goes back and forth until the step limit
    first = env.step_batch(np.array([RIGHT, RIGHT]))
    second = env.step_batch(np.array([RIGHT, LEFT]))
    third = env.step_batch(np.array([RIGHT, RIGHT]))
    assert first.cells.tolist() == [[2, 1], [2, 1]]
    assert second.terminated.tolist() == [True, False]
    assert second.truncated.tolist() == [False, False]
    assert second.reward.tolist() == [-1.0 + 100.0, -1.0]
    assert third.truncated.tolist() == [False, True]
    assert third.terminated.tolist() == [False, False]
    assert third.reward.tolist() == [0.0, -1.0 - 100.0]  # ended episodes earn nothing
    assert third.outcome.tolist()[0] == -1
    assert third.cells.tolist()[0] == [3, 1]  # and do not move
    for step in (first, second, third):
        assert step.cells.dtype.kind == "i" and step.outcome.dtype == np.int8
        assert not (step.terminated & step.truncated).any()

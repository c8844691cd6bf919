"""The fast, seeded grid simulator of the office: one episode at a time or N in parallel.

Built from an `OfficeMap` and fixed exogenous factor values (e.g. ``{"time": "morning"}``). A move
from a cell in area ``A`` is blocked by walkers with the blocking rate ``br`` of ``A`` (0 outside
blocking areas); a block traps the robot with share ``dynamics.trap`` (the episode fails) and
otherwise leaves it in place. An unblocked move goes as intended with the area's success
probability under the factors (`TrueDynamics.success_in`), else veers to the left or right
neighbour of its heading (share ``dynamics.veer``, split evenly) or stays. Targets that are walls
leave the robot in place. Rewards: ``-step_cost`` per move, ``+rmax`` on reaching the goal
(terminated), ``-rmax`` when trapped (terminated) or when the step limit cuts the episode off
(truncated, not terminated).

Outcome codes follow `nav.outcomes.OUTCOMES` (this package may not import nav): 0 intended,
1 veer_left, 2 veer_right, 3 stay, 4 trapped; `OUTCOME_NAMES` holds their values.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from bus.errors import MapError
from bus.messages import Move
from sim_world.office_map import Cell, OfficeMap

OUTCOME_NAMES: tuple[str, ...] = ("intended", "veer_left", "veer_right", "stay", "trapped")
MOVES: tuple[Move, ...] = (Move.UP, Move.DOWN, Move.LEFT, Move.RIGHT)
"""Action index -> move (the order of `nav.outcomes.ACTIONS`)."""
_DX = np.array([0, 0, -1, 1])
_DY = np.array([1, -1, 0, 0])
# outcome offsets relative to heading (dx, dy): intended, veer left (+90 deg), veer right, stay
_OFF_X = np.stack([_DX, -_DY, _DY, 0 * _DX], axis=1)  # [A, 4]
_OFF_Y = np.stack([_DY, _DX, -_DX, 0 * _DY], axis=1)


@dataclass(frozen=True, slots=True)
class GridStep:
    """The result of one move (fits `nav.protocols.NavStep`)."""

    cell: Cell
    reward: float
    terminated: bool
    """The goal was reached or the robot was trapped."""
    truncated: bool
    """The step limit cut the episode off."""
    outcome: str
    """One of `OUTCOME_NAMES`."""
    blocked: bool = False
    """Walkers blocked the move."""


@dataclass(frozen=True, slots=True)
class BatchStep:
    """One move in each of N episodes (fits `nav.protocols.BatchNavStep`)."""

    cells: np.ndarray
    """Cells after the move, int [N, 2]."""
    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    outcome: np.ndarray
    """Outcome codes, int8 [N]; -1 where the episode had already ended."""


def outcome_table(office: OfficeMap, factors: Mapping[str, str] | None = None) -> np.ndarray:
    """True outcome probabilities per cell, float [height, width, 5] (the same for every move).

    Simulator truth: for evaluation (e.g. the optimal policy's success), never for learners.
    """
    f = dict(factors or {})
    for name, value in f.items():
        factor = next((x for x in office.factors if x.name == name), None)
        if factor is None or value not in factor.values:
            raise MapError(f"{office.name}: unknown factor value {name}={value!r}")
    dyn = office.dynamics
    names = office.area_names
    succ_of_area = np.array([dyn.success_in(a, f) for a in names])
    succ = succ_of_area[office.area_grid]
    br = office.blocking_grid()
    fail = 1.0 - succ
    table = np.empty((office.height, office.width, 5))
    table[..., 0] = (1 - br) * succ
    table[..., 1] = (1 - br) * fail * dyn.veer / 2
    table[..., 2] = table[..., 1]
    table[..., 3] = (1 - br) * fail * (1 - dyn.veer) + br * (1 - dyn.trap)
    table[..., 4] = br * dyn.trap
    return table


class GridSimulator:
    """Seeded grid world of an office; `reset`/`step` for one episode, `*_batch` for N."""

    def __init__(
        self,
        office: OfficeMap,
        factors: Mapping[str, str] | None = None,
        rng: np.random.Generator | None = None,
        *,
        max_steps: int = 200,
        step_cost: float = 1.0,
        rmax: float = 100.0,
    ) -> None:
        """Create the simulator.

        Args:
            office: the map (its `dynamics` are the truth simulated).
            factors: exogenous factor values, e.g. ``{"time": "noon"}``; missing factors have no
                effect.
            rng: the only source of randomness (default: seed 0).
            max_steps: step limit of an episode (truncation).
            step_cost: cost of every move.
            rmax: goal bonus, trap and cut-off penalty.
        """
        self.office = office
        self.factors = dict(factors or {})
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.max_steps = int(max_steps)
        self.step_cost = float(step_cost)
        self.rmax = float(rmax)
        table = outcome_table(office, self.factors)
        self._cum = np.cumsum(table, axis=-1)  # [H, W, 5]
        self._cum[..., -1] = 1.0
        self._br = office.blocking_grid()
        self._free = office.free
        self._cell: Cell = office.shop.anchor
        self._goal: Cell = office.shop.anchor
        self._t = 0
        self._done = True
        self._bcells = np.zeros((0, 2), dtype=np.int64)
        self._bgoal = np.zeros(2, dtype=np.int64)
        self._bt = 0
        self._bactive = np.zeros(0, dtype=bool)

    # -- one episode ----------------------------------------------------------------------------

    def reset(self, start: Cell, goal: Cell) -> Cell:
        """Start an episode at `start` towards `goal`."""
        self._check(start, "start")
        self._check(goal, "goal")
        self._cell, self._goal = (int(start[0]), int(start[1])), (int(goal[0]), int(goal[1]))
        self._t, self._done = 0, False
        return self._cell

    def step(self, move: Move) -> GridStep:
        """Execute one move of the current episode (plain Python, one draw per move)."""
        if self._done:
            raise RuntimeError("step() after the episode ended; call reset() first")
        a = MOVES.index(move)
        x, y = self._cell
        u = float(self.rng.random())
        cum = self._cum[y, x]
        o = int(np.searchsorted(cum, u, side="right"))
        o = min(o, 4)
        blocked = o == 4 or (o == 3 and self._blocked_stay(x, y, u))
        self._t += 1
        reward = -self.step_cost
        if o == 4:
            self._done = True
            return GridStep(self._cell, reward - self.rmax, True, False, OUTCOME_NAMES[o], True)
        nx, ny = x + int(_OFF_X[a, o]), y + int(_OFF_Y[a, o])
        if 0 <= nx < self.office.width and 0 <= ny < self.office.height and self._free[ny, nx]:
            self._cell = (nx, ny)
        terminated = self._cell == self._goal
        truncated = (not terminated) and self._t >= self.max_steps
        if terminated:
            reward += self.rmax
        elif truncated:
            reward -= self.rmax
        self._done = terminated or truncated
        return GridStep(self._cell, reward, terminated, truncated, OUTCOME_NAMES[o], blocked)

    def _blocked_stay(self, x: int, y: int, u: float) -> bool:
        # the stay band [cum[2], cum[3]) holds unblocked stays first, then walker blocks
        unblocked_stay = self._cum[y, x, 3] - self._cum[y, x, 2] - self._br[y, x] * (
            1 - self.office.dynamics.trap)
        return bool(u >= self._cum[y, x, 2] + unblocked_stay)

    # -- N episodes at once ---------------------------------------------------------------------

    def reset_batch(self, start: Cell, goal: Cell, n: int) -> np.ndarray:
        """Start N episodes at `start` towards `goal`; returns int [N, 2] cells."""
        self._check(start, "start")
        self._check(goal, "goal")
        self._bcells = np.tile(np.array(start, dtype=np.int64), (int(n), 1))
        self._bgoal = np.array(goal, dtype=np.int64)
        self._bt = 0
        self._bactive = np.ones(int(n), dtype=bool)
        return self._bcells.copy()

    def step_batch(self, actions: np.ndarray) -> BatchStep:
        """One move in every running episode (int [N] action indices of `MOVES`)."""
        act = np.asarray(actions, dtype=np.int64)
        n = len(self._bcells)
        if act.shape != (n,):
            raise ValueError(f"actions must have shape ({n},), not {act.shape}")
        active = self._bactive
        x, y = self._bcells[:, 0], self._bcells[:, 1]
        u = self.rng.random(n)
        o = (u[:, None] >= self._cum[y, x]).sum(axis=1)
        o = np.minimum(o, 4)
        self._bt += 1
        trapped = active & (o == 4)
        oo = np.minimum(o, 3)
        nx = x + _OFF_X[act, oo]
        ny = y + _OFF_Y[act, oo]
        inside = (nx >= 0) & (nx < self.office.width) & (ny >= 0) & (ny < self.office.height)
        ok = inside & active & ~trapped
        ok[ok] = self._free[ny[ok], nx[ok]]
        cells = self._bcells.copy()
        cells[ok, 0], cells[ok, 1] = nx[ok], ny[ok]
        at_goal = active & ~trapped & (cells == self._bgoal).all(axis=1)
        terminated = at_goal | trapped
        truncated = active & ~terminated & (self._bt >= self.max_steps)
        reward = np.where(active, -self.step_cost, 0.0)
        reward += np.where(at_goal, self.rmax, 0.0)
        reward -= np.where(trapped | truncated, self.rmax, 0.0)
        outcome = np.where(active, o, -1).astype(np.int8)
        self._bcells = cells
        self._bactive = active & ~(terminated | truncated)
        return BatchStep(cells=cells.copy(), reward=reward, terminated=terminated,
                         truncated=truncated, outcome=outcome)

    @property
    def batch_active(self) -> np.ndarray:
        """Which batched episodes are still running, bool [N]."""
        return self._bactive.copy()

    def _check(self, cell: Cell, what: str) -> None:
        if not self.office.is_free((int(cell[0]), int(cell[1]))):
            raise MapError(f"{self.office.name}: {what} cell {tuple(cell)} is not a free cell")

"""Walkers in the blocking areas: kinematic people who patrol their area and block at rate br.

The map's semantics (`sim_world.office_map`): a move *from* a cell of blocking area A is blocked
with probability ``br``. The physical world realises exactly that, per move, with people:

* Each walker patrols a loop around its area's cells at walking pace.
* A move attempt begins when the robot reaches the centre of a new cell (moves end on cell
  centres) or sets off from rest again after its last attempt. If the robot is then in a cell of
  area A, the area draws, once per attempt, whether its walkers get in the way (probability
  ``br``, from the seeded Generator).
* If they do, the moment the robot drives forward from that cell's centre with its heading on
  a grid axis (it has turned to face its target), a walker of A steps into the cell ahead and
  stays there until the next attempt begins. The robot's lidar sees a person in the corridor
  ahead: the move is blocked.
* Walkers that are not blocking keep `clear_radius` away from the robot: one whose patrol would
  take it closer waits where it is, or (already too close) steps out of sight, as people step
  into doorways when a robot passes. So unwanted blocks do not happen and the rate stays br.

The trap share of the map's dynamics (a block that ends the episode) and veering are not
modelled physically: a physical block always leaves the robot in place. Pure numpy; the world
moves the pybullet bodies to the positions computed here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sim_world.office_map import Cell, OfficeMap

FloatArray = NDArray[np.float64]

HIDDEN_Z = -5.0
"""Height at which a walker out of sight is parked (below the floor, never hit by the lidar)."""


@dataclass(frozen=True, slots=True)
class WalkerSettings:
    """Walker shape and behaviour."""

    radius: float = 0.17
    """Body radius, metres (a person seen at lidar height)."""
    height: float = 1.7
    """Body height, metres."""
    speed: float = 0.6
    """Patrol speed, m/s."""
    clear_radius: float = 1.0
    """Distance a non-blocking walker keeps from the robot, metres."""


def _perimeter_loop(cells: frozenset[Cell], cell_size: float) -> FloatArray:
    """Cell centres around the area's bounding box (inset to cell centres), as a closed loop."""
    xs = [c[0] for c in cells]
    ys = [c[1] for c in cells]
    x0, x1, y0, y1 = min(xs), max(xs), min(ys), max(ys)
    # A one-cell-wide area is walked up and down its length.
    flat = x0 == x1 or y0 == y1
    pts = [(x0, y0), (x1, y1)] if flat else [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    centres: FloatArray = np.array(pts, dtype=np.float64) + 0.5
    return centres * cell_size


LOOP_STEP = 0.01
"""Spacing of the precomputed points along a patrol loop, metres."""


def _loop_table(pts: FloatArray) -> FloatArray:
    """Points every `LOOP_STEP` metres along the closed polyline through `pts` (at least one)."""
    closed = np.vstack([pts, pts[:1]])
    seg = np.diff(closed, axis=0)
    lengths = np.hypot(seg[:, 0], seg[:, 1])
    total = float(lengths.sum())
    if total <= 0.0:
        return np.asarray(pts[:1], dtype=float)
    s = np.arange(0.0, total, LOOP_STEP)
    cum = np.concatenate([[0.0], np.cumsum(lengths)])
    i = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(lengths) - 1)
    frac = (s - cum[i]) / np.maximum(lengths[i], 1e-12)
    return np.asarray(closed[i] + seg[i] * frac[:, None], dtype=float)


class WalkerField:
    """Positions of every walker over time and the per-move blocking draws.

    Args:
        office: The map (blocking areas, their walker counts and rates).
        rng: The generator of every blocking draw and the patrol phases.
        settings: Walker shape and behaviour.
    """

    def __init__(self, office: OfficeMap, rng: np.random.Generator,
                 settings: WalkerSettings | None = None) -> None:
        self.office = office
        self.settings = settings or WalkerSettings()
        self._rng = rng
        areas: list[str] = []
        tables: list[FloatArray] = []
        owner: list[int] = []
        self.rates: dict[str, float] = {}
        for ba in office.blocking_areas:
            self.rates[ba.name] = ba.blocking_rate
            tables.append(_loop_table(_perimeter_loop(ba.cells, office.cell_size)))
            for _ in range(ba.walkers):
                areas.append(ba.name)
                owner.append(len(tables) - 1)
        self.areas: tuple[str, ...] = tuple(areas)
        """Blocking-area name of each walker."""
        self._owner = np.array(owner, dtype=np.int64)
        # All loops in one table: walker i walks entries offset[i] .. offset[i] + size[i] - 1.
        starts = np.cumsum([0] + [len(t) for t in tables])[:-1]
        self._table = np.vstack(tables) if tables else np.zeros((1, 2))
        self._offset = starts[self._owner] if owner else np.zeros(0, dtype=np.int64)
        self._size = np.array([len(tables[k]) for k in owner], dtype=np.int64)
        self._n_loops = len(tables)
        n = len(areas)
        self.positions = np.zeros((n, 2))
        """Current (x, y) of each walker, metres."""
        self.visible = np.ones(n, dtype=bool)
        """False for walkers stepped out of sight."""
        self._phase = np.zeros(n)
        self._blocker: int | None = None
        self._block_xy = np.zeros(2)
        self._pending: tuple[str, Cell] | None = None
        self.draws: dict[str, list[int]] = {name: [0, 0] for name in self.rates}
        """Per area: [moves attempted, moves blocked] since the start (for tests and logs)."""
        self._attempt_cell: Cell | None = None
        self._area: str | None = None
        self._used = False
        self.reset()

    def reset(self) -> None:
        """New patrol phases, no block in force (walkers are moved, never recreated)."""
        self._blocker = None
        self._pending = None
        self._attempt_cell = None
        self._area = None
        self._used = False
        for k in range(self._n_loops):
            idx = np.flatnonzero(self._owner == k)
            if idx.size:
                total = float(self._size[idx[0]]) * LOOP_STEP
                start = self._rng.uniform(0.0, total)
                self._phase[idx] = start + total * np.arange(idx.size) / idx.size
        self.visible[:] = True
        self._last_t = 0.0
        self._patrol(0.0, None)

    @property
    def blocked_areas(self) -> tuple[str, ...]:
        """Areas whose walker stands in the robot's way now."""
        return () if self._blocker is None else (self.areas[self._blocker],)

    def attempt(self, cell: Cell) -> None:
        """A move attempt begins from `cell`: release any block and draw for this attempt."""
        self._blocker = None
        self._pending = None
        self._attempt_cell = cell
        x, y = cell
        if not (0 <= x < self.office.width and 0 <= y < self.office.height):
            return
        area = self.office.area_of(cell)
        self._area = area if area in self.rates else None
        if area in self.rates:
            blocked = bool(self._rng.random() < self.rates[area])
            if blocked:
                self._pending = (area, cell)

    @property
    def attempt_cell(self) -> Cell | None:
        """The cell the current attempt started from (None before the first)."""
        return self._attempt_cell

    @property
    def attempt_used(self) -> bool:
        """True once the robot drove forward in the current attempt."""
        return self._used

    def robot_sets_off(self, cell: Cell) -> None:
        """The robot sets off from rest in `cell`: a new attempt unless this one is still unused."""
        if cell != self._attempt_cell or self._used:
            self.attempt(cell)
            self._used = False

    def robot_arrives(self, cell: Cell) -> None:
        """The robot reached the centre of `cell`: a new attempt if it is a new cell."""
        if cell != self._attempt_cell:
            self.attempt(cell)
            self._used = False

    def robot_drives(self, heading: float) -> None:
        """The robot drives forward from the attempt's cell centre: a drawn block steps in now."""
        if self._used or self._attempt_cell is None:
            return
        quarter = round(heading / (math.pi / 2.0))
        if abs(heading - quarter * math.pi / 2.0) > math.radians(15.0):
            return
        self._used = True
        if self._area is not None:
            self.draws[self._area][0] += 1
            self.draws[self._area][1] += int(self._pending is not None)
        if self._pending is None:
            return
        area, (cx, cy) = self._pending
        self._pending = None
        dx, dy = ((1, 0), (0, 1), (-1, 0), (0, -1))[quarter % 4]
        target = (cx + dx, cy + dy)
        if not self.office.is_free(target):
            return  # a move into a wall stays anyway; nobody needs to block it
        members = [i for i, a in enumerate(self.areas) if a == area]
        if not members:
            return
        tx, ty = self.office.cell_center(target)
        d = np.hypot(self.positions[members, 0] - tx, self.positions[members, 1] - ty)
        self._blocker = members[int(np.argmin(d))]
        self._block_xy = np.array([tx, ty])

    def update(self, t: float, robot_xy: tuple[float, float]) -> None:
        """Advance every walker to time `t` (seconds) given where the robot is."""
        self._patrol(t, robot_xy)

    def _patrol(self, t: float, robot_xy: tuple[float, float] | None) -> None:
        st = self.settings
        dt = max(0.0, t - self._last_t)
        self._last_t = t
        n = len(self.areas)
        if n == 0:
            return
        proposed_phase = self._phase + st.speed * dt
        step = np.floor(proposed_phase / LOOP_STEP).astype(np.int64) % self._size
        proposed = self._table[self._offset + step]
        if robot_xy is None:
            self._phase = proposed_phase
            self.positions = proposed
            return
        rx, ry = robot_xy
        near_new = np.hypot(proposed[:, 0] - rx, proposed[:, 1] - ry) < st.clear_radius
        near_old = np.hypot(self.positions[:, 0] - rx, self.positions[:, 1] - ry) < st.clear_radius
        move = ~near_new
        self._phase = np.where(move, proposed_phase, self._phase)
        self.positions = np.where(move[:, None], proposed, self.positions)
        self.visible = ~(near_new & near_old)
        if self._blocker is not None:
            self.positions[self._blocker] = self._block_xy
            self.visible[self._blocker] = True

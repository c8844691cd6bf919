"""Outcome classes of one grid move and the geometry that maps (cell, move, outcome) to a cell.

A commanded move ends in one of five ways (`Outcome`): as intended, veered to the left or the right
neighbour of its heading, stayed in place, or trapped (walkers caught the robot: the episode
fails). A target that is a wall or off the grid leaves the robot where it was. `GridGeometry`
numbers the free cells as MDP states (row-major in ``[y, x]``, so state order is stable for a
given free mask) and precomputes every move's targets, so planners and learners share one
indexing. The failure sink is the extra state `GridGeometry.fail` (= number of free cells).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from bus.messages import Move

Cell = tuple[int, int]

ACTIONS: tuple[Move, ...] = (Move.UP, Move.DOWN, Move.LEFT, Move.RIGHT)
"""Action index -> move; MDP action ``a`` is ``ACTIONS[a]``."""
ACTION_INDEX: dict[Move, int] = {m: i for i, m in enumerate(ACTIONS)}


class Outcome(enum.Enum):
    """How one commanded grid move ended."""

    INTENDED = "intended"
    VEER_LEFT = "veer_left"
    VEER_RIGHT = "veer_right"
    STAY = "stay"
    TRAPPED = "trapped"
    """Walkers trapped the robot: the move ends the episode as a failure (a terminal state)."""

    @property
    def code(self) -> int:
        """The outcome's index in `OUTCOMES` (the last axis of count and probability arrays)."""
        return _CODES[self]


OUTCOMES: tuple[Outcome, ...] = tuple(Outcome)
"""Outcome index -> outcome (INTENDED, VEER_LEFT, VEER_RIGHT, STAY, TRAPPED)."""
_CODES = {o: i for i, o in enumerate(OUTCOMES)}
N_ACTIONS = len(ACTIONS)
N_OUTCOMES = len(OUTCOMES)
TRAPPED = Outcome.TRAPPED.code


def offset(move: Move, outcome: Outcome) -> tuple[int, int] | None:
    """Cell offset (dx, dy) of a move's outcome; None for TRAPPED (no cell: the failure sink)."""
    dx, dy = move.delta
    if outcome is Outcome.INTENDED:
        return (dx, dy)
    if outcome is Outcome.VEER_LEFT:
        return (-dy, dx)  # heading rotated +90 degrees
    if outcome is Outcome.VEER_RIGHT:
        return (dy, -dx)
    if outcome is Outcome.STAY:
        return (0, 0)
    return None


def target(free: np.ndarray, cell: Cell, move: Move, outcome: Outcome) -> Cell | None:
    """The cell a move's outcome leads to (the start when blocked by a wall); None if TRAPPED."""
    off = offset(move, outcome)
    if off is None:
        return None
    x, y = cell[0] + off[0], cell[1] + off[1]
    h, w = free.shape
    if 0 <= x < w and 0 <= y < h and free[y, x]:
        return (x, y)
    return cell


@dataclass(frozen=True, slots=True, eq=False)
class GridGeometry:
    """State numbering of the free cells and the precomputed targets of every move outcome."""

    free: np.ndarray
    """bool [height, width], True = traversable (read-only copy)."""
    index: np.ndarray
    """int32 [height, width]: state of each free cell, -1 on walls."""
    cells: np.ndarray
    """int32 [S, 2]: (x, y) of each state."""
    next_state: np.ndarray
    """int32 [S, A, O]: the state each (state, action, outcome) leads to; TRAPPED -> `fail`."""

    @classmethod
    def from_free(cls, free: np.ndarray) -> GridGeometry:
        """Build the geometry of a free mask (``free[y, x]``)."""
        mask = np.array(free, dtype=bool)
        if mask.ndim != 2:
            raise ValueError(f"free mask must be 2-D, got shape {mask.shape}")
        mask.setflags(write=False)
        h, w = mask.shape
        ys, xs = np.nonzero(mask)
        n = len(xs)
        index = np.full((h, w), -1, dtype=np.int32)
        index[ys, xs] = np.arange(n, dtype=np.int32)
        index.setflags(write=False)
        cells = np.stack([xs, ys], axis=1).astype(np.int32)
        cells.setflags(write=False)
        nxt = np.empty((n, N_ACTIONS, N_OUTCOMES), dtype=np.int32)
        own = np.arange(n, dtype=np.int32)
        for a, move in enumerate(ACTIONS):
            for o, outcome in enumerate(OUTCOMES):
                off = offset(move, outcome)
                if off is None:
                    nxt[:, a, o] = n
                    continue
                tx, ty = xs + off[0], ys + off[1]
                inside = (tx >= 0) & (tx < w) & (ty >= 0) & (ty < h)
                tgt = np.full(n, -1, dtype=np.int32)
                tgt[inside] = index[ty[inside], tx[inside]]
                nxt[:, a, o] = np.where(tgt >= 0, tgt, own)
        nxt.setflags(write=False)
        return cls(free=mask, index=index, cells=cells, next_state=nxt)

    @property
    def n_cells(self) -> int:
        """Number of free cells (states other than the failure sink)."""
        return int(self.cells.shape[0])

    @property
    def fail(self) -> int:
        """State index of the failure sink (after TRAPPED)."""
        return self.n_cells

    def state(self, cell: Cell) -> int:
        """The state of a free cell."""
        x, y = int(cell[0]), int(cell[1])
        h, w = self.free.shape
        if not (0 <= x < w and 0 <= y < h) or self.index[y, x] < 0:
            raise ValueError(f"cell {cell} is not a free cell of the grid")
        return int(self.index[y, x])

    def states(self, cells: np.ndarray) -> np.ndarray:
        """States of an int array of cells shaped [..., 2] (x, y); -1 where not free."""
        c = np.asarray(cells)
        return np.asarray(self.index[c[..., 1], c[..., 0]])

    def cell(self, state: int) -> Cell:
        """The cell of a state (not the failure sink)."""
        x, y = self.cells[state]
        return (int(x), int(y))

    def classify(self, state: int, action: int, next_state: int) -> Outcome:
        """The outcome of a move judged from the cells alone.

        STAY when the robot did not move, else the first of INTENDED, VEER_LEFT, VEER_RIGHT that
        leads there. Use it when an environment reports only where the robot ended; a move
        bumped into a wall is then counted as STAY, which changes no transition probability.
        """
        if next_state == state:
            return Outcome.STAY
        row = self.next_state[state, action]
        hits = np.nonzero(row == next_state)[0]
        if len(hits) == 0:
            raise ValueError(
                f"state {next_state} is not reachable from {state} by {ACTIONS[action].value}")
        return OUTCOMES[int(hits[0])]

"""Carries out one grid move physically and reports its outcome as data, as R-Max needs it.

`MoveExecutor` turns a `Move` from the current cell into drive commands on the EKF pose (via
`nav.controller.MoveController`), watches the lidar for obstacles that are not in the map in the
corridor ahead (a walker), waits a little for the way to clear, otherwise backs up to the start
and reports the move as blocked. Every move ends in a `MoveReport`: the cell it ended in (from
the EKF, never from the simulator's truth), the `nav.outcomes.Outcome` that cell means, whether
it was blocked, how long it took; a move that does not finish within the timeout ends where it
is. `Plant` is what the executor drives in-process (the pybullet world fits it without nav
importing it); `PhysicalNavEnvironment` in `nav.navigator` wraps both as a `NavEnvironment`.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from bus.messages import Move, Odom, Scan
from nav.controller import ControllerSettings, MoveController, Phase
from nav.landmarks import ScanMatcher
from nav.outcomes import ACTION_INDEX, Cell, GridGeometry, Outcome


class PlantFrame(Protocol):
    """What a plant returns for one control period."""

    @property
    def odom(self) -> Odom:
        """Odometry increment of the period."""
        ...

    @property
    def scan(self) -> Scan | None:
        """A lidar sweep, on the periods that have one."""
        ...


class Plant(Protocol):
    """A robot to drive in-process, one control period at a time (e.g. the pybullet world)."""

    def command(self, v: float, omega: float) -> None:
        """Set the drive command for the following periods."""
        ...

    def advance(self) -> PlantFrame:
        """Run one control period."""
        ...

    def reset(self, cell: Cell | None = None, theta: float = 0.0) -> None:
        """Put the robot at rest in a cell."""
        ...


class _State(enum.Enum):
    IDLE = "idle"
    MOVING = "moving"
    WAITING = "waiting"
    RETREAT = "retreat"


@dataclass(frozen=True, slots=True)
class ExecutorSettings:
    """Obstacle detection and time limits of one move."""

    corridor_half_width: float = 0.24
    """Half width of the swept corridor checked for obstacles, metres (robot radius + margin)."""
    look_beyond: float = 0.25
    """How far past the target's centre the corridor extends, metres."""
    unexplained_margin: float = 0.12
    """Beam end points farther than this from every wall are obstacles, metres."""
    min_obstacle_points: int = 3
    """Obstacle points in the corridor that make it blocked."""
    block_wait: float = 1.5
    """Seconds to wait for a blocked way to clear before giving up."""
    timeout: float = 20.0
    """Seconds after which a move ends where it is."""


@dataclass(frozen=True, slots=True)
class MoveReport:
    """How one physically executed grid move ended (expected failures are data).

    One move, not a leg: `nav.navigator.NavStack` publishes each as a `bus.messages.MoveResult`
    on ``nav/move`` (what R-Max learns from), and a leg of many moves ends in one
    `bus.messages.NavResult`. It stays apart from `MoveResult` because it carries nav's own
    `Outcome` enum and `timed_out`, which the bus, below nav, cannot name.
    """

    move: Move
    start: Cell
    end: Cell
    outcome: Outcome
    blocked: bool
    duration: float
    """Simulated seconds."""
    timed_out: bool = False


class MoveExecutor:
    """Executes one grid move at a time on the EKF pose.

    Args:
        geometry: The grid's free cells (plain data from the map).
        cell_size: Metres per cell.
        matcher: The scan matcher (its map field tells obstacles from walls).
        settings: Detection and limits.
        controller: Controller gains.
        dt: Control period, seconds.
    """

    def __init__(self, geometry: GridGeometry, cell_size: float, matcher: ScanMatcher,
                 settings: ExecutorSettings | None = None,
                 controller: ControllerSettings | None = None, dt: float = 0.05) -> None:
        self.geometry = geometry
        self.cell_size = cell_size
        self.matcher = matcher
        self.settings = settings or ExecutorSettings()
        self.controller = MoveController(controller, dt)
        self._state = _State.IDLE
        self._move = Move.UP
        self._start: Cell = (0, 0)
        self._t0 = 0.0
        self._blocked_since: float | None = None
        self._blocked = False
        self._clear = True
        self._target_free = True

    @property
    def busy(self) -> bool:
        """True while a move is being executed."""
        return self._state is not _State.IDLE

    def centre(self, cell: Cell) -> tuple[float, float]:
        """World centre of a cell."""
        return ((cell[0] + 0.5) * self.cell_size, (cell[1] + 0.5) * self.cell_size)

    def cell_of(self, x: float, y: float) -> Cell:
        """The cell containing a world point."""
        return (math.floor(x / self.cell_size), math.floor(y / self.cell_size))

    def begin(self, move: Move, start: Cell, t: float) -> None:
        """Start executing `move` from cell `start` at time `t`."""
        dx, dy = move.delta
        self._move, self._start, self._t0 = move, start, t
        self._blocked_since, self._blocked, self._clear = None, False, True
        target = (start[0] + dx, start[1] + dy)
        h, w = self.geometry.free.shape
        self._target_free = bool(0 <= target[0] < w and 0 <= target[1] < h
                                 and self.geometry.free[target[1], target[0]])
        self.controller.begin(self.centre(start), self.centre((start[0] + dx, start[1] + dy)))
        self._state = _State.MOVING

    def observe_scan(self, scan: Scan, pose: np.ndarray) -> bool:
        """Check the corridor ahead against a sweep; returns True when it is clear."""
        st = self.settings
        pts = self.matcher.unexplained_points(np.asarray(scan.ranges), scan.angle_min,
                                              scan.angle_increment, scan.range_max, pose,
                                              st.unexplained_margin)
        ux, uy = self.controller.direction
        dx, dy = self._move.delta
        gx, gy = self.centre((self._start[0] + dx, self._start[1] + dy))
        px, py = float(pose[0]), float(pose[1])
        rel_x, rel_y = pts[:, 0] - px, pts[:, 1] - py
        along = rel_x * ux + rel_y * uy
        across = -rel_x * uy + rel_y * ux
        reach = (gx - px) * ux + (gy - py) * uy + st.look_beyond
        inside = (along > 0.0) & (along < reach) & (np.abs(across) < st.corridor_half_width)
        self._clear = int(inside.sum()) < st.min_obstacle_points
        return self._clear

    def tick(self, t: float, pose: np.ndarray) -> tuple[float, float, MoveReport | None]:
        """The drive command for this period, and the report when the move has ended."""
        x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
        st = self.settings
        if self._state is _State.IDLE:
            return 0.0, 0.0, None
        if not self._target_free:
            return 0.0, 0.0, self._finish(t, x, y)  # into a wall: the move stays, undriven
        if t - self._t0 > st.timeout:
            return 0.0, 0.0, self._finish(t, x, y, timed_out=True)
        if self._state is _State.MOVING:
            if self.controller.phase is Phase.DRIVE and not self._clear:
                self._state = _State.WAITING
                self._blocked_since = t
                self.controller.stop()
                return 0.0, 0.0, None
            v, w = self.controller.command(x, y, th)
            if self.controller.phase is Phase.DONE:
                return 0.0, 0.0, self._finish(t, x, y)
            return v, w, None
        if self._state is _State.WAITING:
            if self._clear:
                self._state = _State.MOVING
                v, w = self.controller.command(x, y, th)
                return v, w, None
            if t - (self._blocked_since or t) >= st.block_wait:
                self._blocked = True
                self._state = _State.RETREAT
                self.controller.reverse_to_start()
            else:
                return 0.0, 0.0, None
        # RETREAT
        v, w = self.controller.command(x, y, th)
        if self.controller.phase is Phase.DONE:
            return 0.0, 0.0, self._finish(t, x, y)
        return v, w, None

    def _finish(self, t: float, x: float, y: float, timed_out: bool = False) -> MoveReport:
        self._state = _State.IDLE
        end = self.cell_of(x, y)
        g = self.geometry
        outcome = Outcome.STAY
        try:
            outcome = g.classify(g.state(self._start), ACTION_INDEX[self._move], g.state(end))
        except ValueError:
            # Ended somewhere no outcome of this move leads (e.g. pushed two cells); the cell
            # is still reported, the move counts as having stayed.
            outcome = Outcome.STAY
        if self._blocked:
            outcome = Outcome.STAY if end == self._start else outcome
        return MoveReport(move=self._move, start=self._start, end=end, outcome=outcome,
                          blocked=self._blocked, duration=t - self._t0, timed_out=timed_out)

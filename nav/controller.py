"""Motion control for one straight grid move: turn in place to face it, then drive the segment.

The controller sees only the EKF pose (never the simulator's truth). Driving tracks the segment
from the start cell's centre to the target's: heading towards a point that pulls the robot back
onto the line, speed limited by acceleration, the distance left (so it stops on the target) and
a cap. Reversing back to the start (after a blocked move) keeps the heading and backs up.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass


class Phase(enum.Enum):
    """Where the controller is in a move."""

    ALIGN = "align"
    DRIVE = "drive"
    REVERSE = "reverse"
    DONE = "done"


@dataclass(frozen=True, slots=True)
class ControllerSettings:
    """Gains and limits."""

    max_v: float = 0.5
    """Forward speed cap, m/s."""
    max_omega: float = 2.0
    """Turn-rate cap, rad/s."""
    accel: float = 1.0
    """Acceleration and braking limit, m/s^2."""
    k_heading: float = 4.0
    """Turn rate per radian of heading error, 1/s."""
    k_lateral: float = 3.0
    """Heading correction per metre off the line, rad/m."""
    align_tolerance: float = 0.08
    """Heading error under which turning in place ends and driving starts, radians."""
    arrive_tolerance: float = 0.02
    """Distance to the target under which the move has arrived, metres."""


def wrap(a: float) -> float:
    """Wrap an angle into (-pi, pi]."""
    return math.atan2(math.sin(a), math.cos(a))


class MoveController:
    """Drives from one point to another along a straight line.

    Args:
        settings: Gains and limits.
        dt: Control period, seconds (for the acceleration limit).
    """

    def __init__(self, settings: ControllerSettings | None = None, dt: float = 0.05) -> None:
        self.settings = settings or ControllerSettings()
        self.dt = dt
        self.phase = Phase.DONE
        self._start = (0.0, 0.0)
        self._goal = (0.0, 0.0)
        self._dir = (1.0, 0.0)
        self._v = 0.0

    def begin(self, start: tuple[float, float], goal: tuple[float, float]) -> None:
        """Start a move from `start` to `goal` (world metres)."""
        self._start, self._goal = start, goal
        dx, dy = goal[0] - start[0], goal[1] - start[1]
        n = math.hypot(dx, dy)
        self._dir = (dx / n, dy / n) if n > 1e-9 else (1.0, 0.0)
        self._v = 0.0
        self.phase = Phase.ALIGN

    def reverse_to_start(self) -> None:
        """Back up along the line to the start point."""
        self._v = 0.0
        self.phase = Phase.REVERSE

    def stop(self) -> None:
        """Forget the speed (the robot is held still by its caller)."""
        self._v = 0.0

    @property
    def direction(self) -> tuple[float, float]:
        """Unit vector of the move."""
        return self._dir

    def command(self, x: float, y: float, theta: float) -> tuple[float, float]:
        """The twist ``(v, omega)`` for the current pose; updates `phase`."""
        st = self.settings
        ux, uy = self._dir
        path_heading = math.atan2(uy, ux)
        if self.phase is Phase.ALIGN:
            err = wrap(path_heading - theta)
            if abs(err) > st.align_tolerance:
                return 0.0, _clip(st.k_heading * err, st.max_omega)
            self.phase = Phase.DRIVE
        if self.phase is Phase.DRIVE:
            remaining = (self._goal[0] - x) * ux + (self._goal[1] - y) * uy
            if remaining < st.arrive_tolerance:
                self.phase = Phase.DONE
                self._v = 0.0
                return 0.0, 0.0
            lateral = -(x - self._start[0]) * uy + (y - self._start[1]) * ux
            desired = path_heading - math.atan(st.k_lateral * lateral)
            omega = _clip(st.k_heading * wrap(desired - theta), st.max_omega)
            v = min(st.max_v, self._v + st.accel * self.dt,
                    math.sqrt(2.0 * st.accel * max(remaining, 0.0)) + 0.02)
            self._v = max(v, 0.01)
            return self._v, omega
        if self.phase is Phase.REVERSE:
            behind = (x - self._start[0]) * ux + (y - self._start[1]) * uy
            if behind < st.arrive_tolerance:
                self.phase = Phase.DONE
                self._v = 0.0
                return 0.0, 0.0
            lateral = -(x - self._start[0]) * uy + (y - self._start[1]) * ux
            desired = path_heading + math.atan(st.k_lateral * lateral)
            omega = _clip(st.k_heading * wrap(desired - theta), st.max_omega)
            speed = min(0.5 * st.max_v, abs(self._v) + st.accel * self.dt,
                        math.sqrt(2.0 * st.accel * behind) + 0.02)
            self._v = -max(speed, 0.01)
            return self._v, omega
        return 0.0, 0.0


def _clip(value: float, limit: float) -> float:
    return max(-limit, min(limit, value))

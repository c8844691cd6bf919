"""Motion control for one straight grid move: turn in place to face it, then drive the segment.

The controller sees only the EKF pose (never the simulator's truth). Driving tracks the segment
from the start cell's centre to the target's: heading towards a point that pulls the robot back
onto the line, speed limited by acceleration, the distance left (so it stops on the target) and
a cap. Reversing back to the start (after a blocked move) keeps the heading and backs up.

`CommandPredictor` compensates actuation latency: when a command only drives the base some
periods after the odometry it answers (commands still in flight), the controller is given the
pose predicted for the moment the new command takes effect instead of the measured one.
"""

from __future__ import annotations

import enum
import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from nav.angles import wrap_angle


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
            err = wrap_angle(path_heading - theta)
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
            omega = _clip(st.k_heading * wrap_angle(desired - theta), st.max_omega)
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
            omega = _clip(st.k_heading * wrap_angle(desired - theta), st.max_omega)
            speed = min(0.5 * st.max_v, abs(self._v) + st.accel * self.dt,
                        math.sqrt(2.0 * st.accel * behind) + 0.02)
            self._v = -max(speed, 0.01)
            return self._v, omega
        return 0.0, 0.0


def _clip(value: float, limit: float) -> float:
    return max(-limit, min(limit, value))


@dataclass(frozen=True, slots=True)
class BaseLimits:
    """How fast the drive base follows a command, as `CommandPredictor` models it.

    The base ramps its wheel speeds towards each new command (the defaults are those of the
    simulated robot's motor driver, `sim_world.robot.RobotSpec`).
    """

    max_accel: float = 1.5
    """Forward acceleration limit, m/s^2."""
    max_alpha: float = 6.0
    """Turn-rate acceleration limit, rad/s^2."""


class CommandPredictor:
    """Predicts the pose at which a new command will start to act, from the commands in flight.

    With a command delay of ``n`` periods, a command computed from the odometry that closes
    period ``k`` first drives period ``k + n + 1``; periods ``k + 1 .. k + n`` are driven by
    the ``n`` commands sent before it. Planning on the measured pose would then act on a pose
    ``n`` periods old (the robot overshoots its stops and oscillates around its headings), so
    the controller is given the pose after those ``n`` periods instead: the estimate rolled
    forward with the base's speed ramping towards each command in flight, one period at a time
    (the base holds its speed for a period). With ``n = 0`` the prediction is the estimate.

    Args:
        delay: Commands in flight (the simulator's lock-step lag, periods; 0 = none).
        dt: Control period, seconds.
        limits: The base's acceleration limits.
    """

    def __init__(self, delay: int = 0, dt: float = 0.05, limits: BaseLimits | None = None
                 ) -> None:
        if delay < 0:
            raise ValueError(f"command delay must be at least 0 periods, not {delay}")
        self.delay = delay
        self.dt = dt
        self.limits = limits or BaseLimits()
        self._sent: deque[tuple[float, float]] = deque(maxlen=max(delay, 1))

    def reset(self) -> None:
        """Forget the commands in flight (the base was put at rest)."""
        self._sent.clear()

    def sent(self, v: float, omega: float) -> None:
        """Record the command just sent (it is in flight for the next `delay` periods)."""
        if self.delay:
            self._sent.append((v, omega))

    def predict(self, pose: np.ndarray, v: float, omega: float) -> np.ndarray:
        """The pose ``(x, y, theta)`` after the commands in flight.

        Args:
            pose: The current estimate ``(x, y, theta)``.
            v: The base's current forward speed (m/s), e.g. the last odometry increment / dt.
            omega: Its current turn rate (rad/s).
        """
        if not self.delay or not self._sent:
            return pose
        x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
        dt = self.dt
        dv, dw = self.limits.max_accel * dt, self.limits.max_alpha * dt
        for cv, cw in self._sent:
            v += min(dv, max(-dv, cv - v))
            omega += min(dw, max(-dw, cw - omega))
            mid = th + 0.5 * omega * dt
            x += v * dt * math.cos(mid)
            y += v * dt * math.sin(mid)
            th = wrap_angle(th + omega * dt)
        return np.array([x, y, th])

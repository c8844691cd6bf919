"""The differential-drive robot in the pybullet world: its URDF body, wheel odometry and lidar.

The robot is a real multibody (``assets/diffbot.urdf``): a cylinder base on two motor-driven
wheels and two frictionless casters, so it accelerates, slips and is stopped by walkers and walls
as physics says, and its odometry is read from the wheel joint angles, not from the true pose.
Noise is added on top of that physics: a random-walk error per wheel that grows with the square
root of the distance rolled, and per-beam range noise and dropout on the lidar. All noise comes
from a numpy Generator handed in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from sim_world.bullet import BulletSession

FloatArray = NDArray[np.float64]

URDF_PATH = Path(__file__).with_name("assets") / "diffbot.urdf"
"""The robot's URDF (wheel radius 0.05 m, wheel separation 0.34 m, base radius 0.2 m)."""

WHEEL_JOINTS = (0, 1)
"""Joint indices of the left and right wheel in the URDF."""
BASE_Z = 0.1
"""Height of the base centre above the ground when resting on its wheels, metres."""


@dataclass(frozen=True, slots=True)
class RobotSpec:
    """Geometry, limits and noise of the robot and its lidar (defaults match the URDF)."""

    radius: float = 0.2
    """Base radius, metres (lidar rays start outside it, so the robot never sees itself)."""
    wheel_radius: float = 0.05
    """Wheel radius, metres."""
    wheel_separation: float = 0.34
    """Distance between the wheel contact points, metres."""
    max_v: float = 0.8
    """Forward speed limit, m/s."""
    max_omega: float = 2.5
    """Turn-rate limit, rad/s."""
    wheel_torque: float = 1.5
    """Motor torque limit per wheel, N m (below what the tyres can transmit, so they grip)."""
    wheel_friction: float = 1.5
    """Tyre friction coefficient (pybullet multiplies it by the ground's 1.0)."""
    max_accel: float = 1.5
    """The base's own acceleration limit (its motor driver ramps commands), m/s^2."""
    max_alpha: float = 6.0
    """The base's angular acceleration limit, rad/s^2."""
    odom_noise: float = 0.004
    """Wheel travel noise, metres per sqrt(metre) rolled (random walk per wheel)."""
    lidar_beams: int = 360
    """Beams per sweep, evenly spread over 360 degrees starting at -pi."""
    lidar_range_max: float = 8.0
    """Maximum range, metres; beyond it (or on dropout) a beam reports this value."""
    lidar_range_min: float = 0.05
    """Minimum range measured from the robot centre, metres (rays start at `radius` + 0.01)."""
    lidar_height: float = 0.3
    """Height of the scan plane above the ground, metres (above the base, below wall tops)."""
    lidar_noise: float = 0.01
    """Range noise standard deviation, metres."""
    lidar_dropout: float = 0.01
    """Probability that a beam returns nothing (reported as `lidar_range_max`)."""


def wheel_speeds(spec: RobotSpec, v: float, omega: float) -> tuple[float, float]:
    """Wheel angular speeds (rad/s, left and right) for a body twist, after clamping the twist."""
    v = min(max(v, -spec.max_v), spec.max_v)
    omega = min(max(omega, -spec.max_omega), spec.max_omega)
    half = 0.5 * spec.wheel_separation * omega
    return (v - half) / spec.wheel_radius, (v + half) / spec.wheel_radius


def odometry_increment(spec: RobotSpec, d_left: float, d_right: float) -> tuple[float, float,
                                                                                 float]:
    """Body-frame increment ``(dx, dy, dtheta)`` from wheel travel (arc model, metres)."""
    dtheta = (d_right - d_left) / spec.wheel_separation
    ds = 0.5 * (d_right + d_left)
    if abs(dtheta) < 1e-9:
        return ds, 0.0, dtheta
    # Exact for a constant-curvature arc: chord of length 2 R sin(dtheta/2) at angle dtheta/2.
    chord = ds * math.sin(0.5 * dtheta) / (0.5 * dtheta)
    return chord * math.cos(0.5 * dtheta), chord * math.sin(0.5 * dtheta), dtheta


def odometry_covariance(spec: RobotSpec, d_left: float, d_right: float) -> tuple[float, ...]:
    """Covariance of the increment implied by the per-wheel noise model (row-major 3x3).

    Small-angle Jacobian of ``(dx, dy, dtheta)`` with respect to the wheel travels: ``dx`` is
    their mean, ``dtheta`` their difference over the wheel separation; a tiny lateral term keeps
    the matrix full rank.
    """
    var_l = spec.odom_noise**2 * abs(d_left) + 1e-12
    var_r = spec.odom_noise**2 * abs(d_right) + 1e-12
    b = spec.wheel_separation
    xx = 0.25 * (var_l + var_r)
    xt = 0.5 * (var_r - var_l) / b
    tt = (var_l + var_r) / (b * b)
    yy = 0.01 * xx
    return (xx, 0.0, xt, 0.0, yy, 0.0, xt, 0.0, tt)


class WheelOdometry:
    """Turns wheel joint angles into noisy body-frame increments."""

    def __init__(self, spec: RobotSpec, rng: np.random.Generator) -> None:
        self._spec = spec
        self._rng = rng
        self._last: FloatArray | None = None

    def reset(self, angles: FloatArray) -> None:
        """Start counting from these wheel angles."""
        self._last = angles.astype(float).copy()

    def increment(self, angles: FloatArray) -> tuple[float, float, float, tuple[float, ...]]:
        """Noisy ``(dx, dy, dtheta, covariance)`` since the previous call."""
        if self._last is None:
            self._last = angles.astype(float).copy()
        travel = (angles - self._last) * self._spec.wheel_radius
        self._last = angles.astype(float).copy()
        d_left, d_right = float(travel[0]), float(travel[1])
        sigma = self._spec.odom_noise * np.sqrt(np.abs(travel))
        noise = self._rng.normal(0.0, 1.0, 2) * sigma
        d_left += float(noise[0])
        d_right += float(noise[1])
        dx, dy, dtheta = odometry_increment(self._spec, d_left, d_right)
        return dx, dy, dtheta, odometry_covariance(self._spec, d_left, d_right)


class Lidar:
    """A planar 360-beam lidar cast with one `rayTestBatch` per sweep."""

    def __init__(self, spec: RobotSpec, rng: np.random.Generator) -> None:
        self._spec = spec
        self._rng = rng
        n = spec.lidar_beams
        self.angle_min = -math.pi
        self.angle_increment = 2.0 * math.pi / n
        self.angles = self.angle_min + self.angle_increment * np.arange(n)
        self._start_r = spec.radius + 0.01
        self._span = spec.lidar_range_max - self._start_r
        # The same rays in the base frame (the lidar is mounted on the base, above its centre).
        c, s = np.cos(self.angles), np.sin(self.angles)
        z = np.full_like(c, spec.lidar_height - BASE_Z)
        self._local_starts = np.stack([self._start_r * c, self._start_r * s, z], 1).tolist()
        r = spec.lidar_range_max
        self._local_ends = np.stack([r * c, r * s, z], 1).tolist()

    def rays(self, x: float, y: float, theta: float) -> tuple[FloatArray, FloatArray]:
        """World-frame ray starts and ends for a robot pose, each (n, 3)."""
        world = self.angles + theta
        c, s = np.cos(world), np.sin(world)
        z = np.full_like(c, self._spec.lidar_height)
        starts = np.stack([x + self._start_r * c, y + self._start_r * s, z], axis=1)
        r = self._spec.lidar_range_max
        ends = np.stack([x + r * c, y + r * s, z], axis=1)
        return starts, ends

    def sweep(self, session: BulletSession, body: int) -> FloatArray:
        """Measured ranges (metres) from the lidar mounted on `body`.

        True range plus noise; dropouts and beams without a return report `range_max`.
        """
        fractions = session.ray_batch_from_body(body, self._local_starts, self._local_ends)
        spec = self._spec
        true_r = self._start_r + fractions * self._span
        noisy = true_r + self._rng.normal(0.0, spec.lidar_noise, true_r.shape)
        missing = (fractions >= 1.0) | (self._rng.random(true_r.shape) < spec.lidar_dropout)
        ranges = np.clip(noisy, spec.lidar_range_min, spec.lidar_range_max)
        ranges[missing] = spec.lidar_range_max
        return ranges

    def draw(self, session: BulletSession, x: float, y: float, theta: float,
             ranges: FloatArray) -> None:
        """Draw the sweep's beams in the GUI (every fourth beam, to keep the window fast)."""
        if not session.gui:
            return
        idx = np.arange(0, ranges.shape[0], 4)
        world = self.angles[idx] + theta
        z = np.full(idx.shape, self._spec.lidar_height)
        starts = np.stack([np.full(idx.shape, x), np.full(idx.shape, y), z], axis=1)
        ends = np.stack([x + ranges[idx] * np.cos(world), y + ranges[idx] * np.sin(world), z],
                        axis=1)
        session.draw_segments(starts, ends)


class Robot:
    """The robot body in a session: drive it with a twist, read its odometry, truth and lidar."""

    def __init__(self, session: BulletSession, spec: RobotSpec, rng: np.random.Generator,
                 x: float = 0.0, y: float = 0.0, theta: float = 0.0) -> None:
        self.session = session
        self.spec = spec
        self.body = session.load_urdf(URDF_PATH, x, y, BASE_Z, theta)
        for link in WHEEL_JOINTS:
            session.set_friction(self.body, link, lateral=spec.wheel_friction)
        # The base link carries the two caster balls: frictionless, so all traction is the wheels'.
        session.set_friction(self.body, -1, lateral=0.0)
        self.odometry = WheelOdometry(spec, rng)
        self.lidar = Lidar(spec, rng)
        self._target = (0.0, 0.0)
        self._current = (0.0, 0.0)
        self._hold: tuple[float, ...] | None = None
        self.drive(0.0, 0.0)
        self.update_motors(0.0)
        self.odometry.reset(session.joint_positions(self.body, WHEEL_JOINTS))

    def reset(self, x: float, y: float, theta: float) -> None:
        """Teleport to a pose at rest (no reload) and restart odometry."""
        self.session.set_pose2d(self.body, x, y, BASE_Z, theta)
        self.session.reset_joints(self.body, WHEEL_JOINTS)
        self._current = (0.0, 0.0)
        self._hold = None
        self.drive(0.0, 0.0)
        self.update_motors(0.0)
        self.odometry.reset(self.session.joint_positions(self.body, WHEEL_JOINTS))

    def drive(self, v: float, omega: float) -> None:
        """Set the commanded body twist (m/s, rad/s); `update_motors` ramps towards it."""
        self._target = (float(v), float(omega))

    def update_motors(self, dt: float) -> None:
        """Ramp the wheel motors towards the commanded twist for a period of `dt` seconds.

        Like a real base's motor driver, the ramp keeps the tyres from slipping when a command
        jumps (pybullet's velocity motors would otherwise spin the wheels up in one step).
        """
        (tv, tw), (cv, cw) = self._target, self._current
        dv, dw = self.spec.max_accel * dt, self.spec.max_alpha * dt
        cv += min(dv, max(-dv, tv - cv))
        cw += min(dw, max(-dw, tw - cw))
        self._current = (cv, cw)
        if (tv, tw) == (0.0, 0.0) and (cv, cw) == (0.0, 0.0):
            # At rest the driver holds the wheels where they are (a brake): velocity motors at
            # zero let the base creep over long idle spells, and a crept base clips the shop
            # door's jamb on its next move (`test_a_robot_at_rest_stays_put` bounds the drift;
            # docs/calibration.md). pybullet keeps a motor's mode and target until they are set
            # again, so the hold is set once, when the base comes to rest.
            if self._hold is None:
                self._hold = tuple(float(a) for a in self.session.joint_positions(
                    self.body, WHEEL_JOINTS))
                self.session.hold_joint_positions(self.body, WHEEL_JOINTS, self._hold,
                                                  self.spec.wheel_torque)
            return
        self._hold = None
        left, right = wheel_speeds(self.spec, cv, cw)
        self.session.set_joint_velocities(self.body, WHEEL_JOINTS, (left, right),
                                          self.spec.wheel_torque)

    def truth(self) -> tuple[float, float, float]:
        """True planar pose ``(x, y, theta)``."""
        return self.session.pose2d(self.body)

    def odom(self) -> tuple[float, float, float, tuple[float, ...]]:
        """Noisy wheel-odometry increment since the last call, with its covariance."""
        return self.odometry.increment(self.session.joint_positions(self.body, WHEEL_JOINTS))

    def scan(self) -> FloatArray:
        """One lidar sweep from the true pose (ranges in metres)."""
        ranges = self.lidar.sweep(self.session, self.body)
        if self.session.gui:
            x, y, theta = self.truth()
            self.lidar.draw(self.session, x, y, theta, ranges)
        return ranges

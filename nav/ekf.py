"""EKF localisation on filterpy: odometry prediction, map-based pose updates, Mahalanobis gating.

The state is the planar pose ``(x, y, theta)``. Prediction composes the wheel-odometry increment
(robot frame) onto the pose with its Jacobians; the update takes a pose measurement from scan-to-
map matching (`nav.landmarks.ScanMatcher`), whose covariance comes from the matcher's Hessian, so
a corridor constrains the pose only across the corridor. Every update is gated on its normalised
innovation squared (NIS): a scan corrupted by walkers that drags the match away is rejected.
Angle residuals are wrapped into (-pi, pi]. This is the only module that imports filterpy.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter
from numpy.typing import NDArray

from bus.messages import Odom, Pose, Scan
from nav.angles import wrap_angle
from nav.landmarks import ScanMatcher

FloatArray = NDArray[np.float64]

CHI2_3DOF_999 = 16.266
"""99.9 % quantile of the chi-square distribution with 3 degrees of freedom."""


def _pose_residual(z: FloatArray, hx: FloatArray) -> FloatArray:
    y = np.asarray(z, dtype=float).reshape(3, 1) - np.asarray(hx, dtype=float).reshape(3, 1)
    y[2, 0] = wrap_angle(float(y[2, 0]))
    return np.asarray(y, dtype=float)


def _identity_jacobian(_x: FloatArray) -> FloatArray:
    return np.eye(3)


def _identity(x: FloatArray) -> FloatArray:
    return x


@dataclass(frozen=True, slots=True)
class EkfSettings:
    """Noise floors and gating of the localiser."""

    slip_translation: float = 0.02
    """Extra translation noise per metre driven (std, m/m): wheel slip beyond the odometry's own."""
    slip_rotation: float = 0.02
    """Extra heading noise per radian turned (std, rad/rad)."""
    slip_rotation_per_m: float = 0.005
    """Extra heading noise per metre driven (std, rad/m)."""
    gate: float = CHI2_3DOF_999
    """NIS above which a pose measurement is rejected (chi-square, 3 dof)."""
    relocalise_after: int = 20
    """Consecutive rejected updates after which a good-quality match is forced in (recovery)."""
    relocalise_inflation: float = 4.0
    """Covariance inflation applied before a forced update."""


@dataclass(frozen=True, slots=True)
class UpdateReport:
    """What one measurement update did (data for logs and tests)."""

    accepted: bool
    """True when the measurement changed the estimate."""
    nis: float
    """Normalised innovation squared of the measurement against the prediction."""
    forced: bool = False
    """True when a rejected streak ended in a forced (relocalising) update."""


class _OdometryEKF(ExtendedKalmanFilter):  # type: ignore[misc]
    """filterpy's EKF with the odometry composition as its nonlinear state transition."""

    increment: FloatArray
    x: FloatArray

    def predict_x(self, u: object = 0) -> None:
        x, y, th = (float(v) for v in self.x[:, 0])
        dx, dy, dth = (float(v) for v in self.increment)
        c, s = math.cos(th), math.sin(th)
        self.x = np.array([[x + c * dx - s * dy], [y + s * dx + c * dy], [wrap_angle(th + dth)]])


class PoseEkf:
    """Planar pose EKF.

    Args:
        x: Initial x, metres.
        y: Initial y, metres.
        theta: Initial heading, radians.
        covariance: Initial 3x3 covariance.
        settings: Noise floors and gating.
    """

    def __init__(self, x: float, y: float, theta: float, covariance: FloatArray,
                 settings: EkfSettings | None = None) -> None:
        self.settings = settings or EkfSettings()
        self._kf = _OdometryEKF(dim_x=3, dim_z=3)
        self.reset(x, y, theta, covariance)

    def reset(self, x: float, y: float, theta: float, covariance: FloatArray) -> None:
        """Restart from a pose and covariance."""
        self._kf.x = np.array([[x], [y], [wrap_angle(theta)]])
        self._kf.P = _symmetrise(np.asarray(covariance, dtype=float).reshape(3, 3))
        self._rejected = 0
        self.last_nis: float | None = None

    @property
    def mean(self) -> FloatArray:
        """Current estimate ``[x, y, theta]`` (a copy)."""
        return np.asarray(self._kf.x[:, 0], dtype=float).copy()

    @property
    def covariance(self) -> FloatArray:
        """Current 3x3 covariance (a copy)."""
        return np.asarray(self._kf.P, dtype=float).copy()

    def predict(self, dx: float, dy: float, dtheta: float,
                covariance: FloatArray | None = None) -> None:
        """Compose a robot-frame odometry increment onto the estimate.

        ``x' = x + R(theta) [dx, dy]``, ``theta' = theta + dtheta``; ``P' = F P F^T + V Q V^T``
        with ``F = d(x')/d(x)``, ``V = d(x')/d(increment)`` and ``Q`` the increment's covariance
        plus slip floors proportional to the motion.
        """
        kf = self._kf
        th = float(kf.x[2, 0])
        c, s = math.cos(th), math.sin(th)
        kf.F = np.array([[1.0, 0.0, -s * dx - c * dy], [0.0, 1.0, c * dx - s * dy],
                         [0.0, 0.0, 1.0]])
        v = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        q = np.zeros((3, 3)) if covariance is None else np.asarray(covariance, float).reshape(3, 3)
        st = self.settings
        dist = math.hypot(dx, dy)
        q = q + np.diag([
            (st.slip_translation * dist) ** 2 + 1e-10,
            (st.slip_translation * dist) ** 2 + 1e-10,
            (st.slip_rotation * abs(dtheta) + st.slip_rotation_per_m * dist) ** 2 + 1e-10,
        ])
        kf.Q = v @ q @ v.T
        kf.increment = np.array([dx, dy, dtheta], dtype=float)
        kf.predict()
        kf.P = 0.5 * (kf.P + kf.P.T)  # F P F^T + Q of a PSD P stays PSD; keep it exactly symmetric

    def innovation(self, z: FloatArray, r: FloatArray) -> tuple[FloatArray, FloatArray, float]:
        """Residual (angle wrapped), its covariance S and the NIS of a pose measurement."""
        y = _pose_residual(z, self._kf.x)
        s = self._kf.P + np.asarray(r, dtype=float).reshape(3, 3)
        nis = float((y.T @ np.linalg.solve(s, y))[0, 0])
        return y, s, nis

    def update_pose(self, z: FloatArray, r: FloatArray, *, good_match: bool = True
                    ) -> UpdateReport:
        """Fuse a map-based pose measurement ``z = (x, y, theta)`` with covariance ``r``.

        The measurement is rejected when its NIS exceeds the gate. After a streak of
        `relocalise_after` rejections, a measurement flagged `good_match` (most beams explained
        by the map) is forced in with the prior inflated, so a filter that became overconfident
        recovers instead of diverging.
        """
        r = _symmetrise(np.asarray(r, dtype=float).reshape(3, 3))
        _, _, nis = self.innovation(z, r)
        self.last_nis = nis
        forced = False
        if nis > self.settings.gate:
            self._rejected += 1
            if not (good_match and self._rejected >= self.settings.relocalise_after):
                return UpdateReport(accepted=False, nis=nis)
            self._kf.P = self._kf.P * self.settings.relocalise_inflation + r
            forced = True
        self._rejected = 0
        kf = self._kf
        kf.update(np.asarray(z, dtype=float).reshape(3, 1), _identity_jacobian, _identity, R=r,
                  residual=_pose_residual)
        kf.x[2, 0] = wrap_angle(float(kf.x[2, 0]))
        kf.P = _symmetrise(kf.P)
        return UpdateReport(accepted=True, nis=nis, forced=forced)


def _symmetrise(p: FloatArray) -> FloatArray:
    """Force exact symmetry and clip tiny negative eigenvalues left by rounding."""
    p = 0.5 * (p + p.T)
    w, vecs = np.linalg.eigh(p)
    if float(w.min()) < 1e-12:
        w = np.maximum(w, 1e-12)
        p = (vecs * w) @ vecs.T
        p = 0.5 * (p + p.T)
    return np.asarray(p, dtype=float)


class Localizer:
    """EKF localisation fed by bus messages: `Odom` predicts, `Scan` matched to the map updates.

    Args:
        matcher: Scan-to-map matcher on the known map.
        x: Initial x, metres.
        y: Initial y, metres.
        theta: Initial heading, radians.
        settings: EKF noise floors and gating.
        initial_sigma: Initial standard deviations (x, y: metres; theta: radians).
        nis_log: NIS values kept (most recent last).
    """

    def __init__(self, matcher: ScanMatcher, x: float, y: float, theta: float,
                 settings: EkfSettings | None = None,
                 initial_sigma: tuple[float, float, float] = (0.05, 0.05, 0.05),
                 nis_log: int = 10_000) -> None:
        self.matcher = matcher
        self.initial_sigma = initial_sigma
        self.ekf = PoseEkf(x, y, theta, np.diag(np.square(initial_sigma)), settings)
        self.nis: deque[float] = deque(maxlen=nis_log)
        """Normalised innovation squared of every pose measurement (accepted or not)."""
        self.accepted = 0
        self.rejected = 0
        self.no_match = 0

    def reset(self, x: float, y: float, theta: float) -> None:
        """Restart at a known pose (e.g. the start of a navigation episode)."""
        self.ekf.reset(x, y, theta, np.diag(np.square(self.initial_sigma)))

    def on_odom(self, odom: Odom) -> None:
        """Predict with one odometry increment."""
        self.ekf.predict(odom.dx, odom.dy, odom.dtheta, np.asarray(odom.covariance))

    def on_scan(self, scan: Scan) -> UpdateReport | None:
        """Match the scan against the map and fuse the resulting pose; None if no match."""
        m = self.matcher.match(np.asarray(scan.ranges), scan.angle_min, scan.angle_increment,
                               scan.range_max, self.ekf.mean, scan.range_min)
        if m is None:
            self.no_match += 1
            return None
        report = self.ekf.update_pose(m.pose, m.covariance,
                                      good_match=m.inlier_fraction > 0.8 and m.rms < 0.03)
        self.nis.append(report.nis)
        if report.accepted:
            self.accepted += 1
        else:
            self.rejected += 1
        return report

    def pose(self, stamp: float, cell_size: float) -> Pose:
        """The estimate as a bus `Pose` (with its grid cell)."""
        x, y, th = (float(v) for v in self.ekf.mean)
        cell = (math.floor(x / cell_size), math.floor(y / cell_size))
        return Pose(stamp=stamp, x=x, y=y, theta=th, cell=cell,
                    covariance=tuple(float(c) for c in self.ekf.covariance.ravel()),
                    nis=self.ekf.last_nis)

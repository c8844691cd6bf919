"""Conformance suite every localiser passes (today one: the EKF `nav.ekf.Localizer`).

What `nav.navigator.NavStack` relies on: `reset` puts the estimate at a known pose; `on_odom`
composes a robot-frame increment onto it (the uncertainty grows); `on_scan` with a scan that
fits the map pulls the estimate to the true pose (the uncertainty shrinks) and one that does
not fit leaves it; `pose` reports it as a bus `Pose` with its grid cell and a covariance that
stays symmetric positive semi-definite whatever the sequence of inputs.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from bus.messages import Odom, Pose, Scan
from nav.ekf import Localizer
from nav.landmarks import ScanMatcher
from tests.fixtures.scans import box_field, scan_from

CELL = 0.5
STEP = 2 * math.pi / 360

Make = Callable[[ScanMatcher, float, float, float], Localizer]
LOCALIZERS = [pytest.param(lambda m, x, y, th: Localizer(m, x, y, th), id="ekf")]


@pytest.fixture(scope="module")
def matcher() -> ScanMatcher:
    return ScanMatcher(box_field())


def _scan(x: float, y: float, th: float, stamp: float = 0.1) -> Scan:
    ranges = scan_from(box_field(), x, y, th)
    return Scan(stamp=stamp, angle_min=-math.pi, angle_increment=STEP, range_max=8.0,
                ranges=tuple(float(r) for r in ranges))


def _cov(pose: Pose) -> np.ndarray:
    return np.asarray(pose.covariance, dtype=float).reshape(3, 3)


def _assert_symmetric_psd(pose: Pose) -> None:
    c = _cov(pose)
    assert np.array_equal(c, c.T)
    assert float(np.linalg.eigvalsh(c).min()) >= 0.0


@pytest.mark.parametrize("make", LOCALIZERS)
def test_reset_puts_the_estimate_at_the_pose(make: Make, matcher: ScanMatcher) -> None:
    loc = make(matcher, 1.0, 1.0, 0.0)
    loc.reset(1.3, 2.2, 2 * math.pi + 0.5)
    pose = loc.pose(0.0, CELL)
    assert (pose.x, pose.y, pose.theta) == pytest.approx((1.3, 2.2, 0.5))
    assert pose.cell == (2, 4)  # floor(x / cell size), floor(y / cell size)
    assert -math.pi < pose.theta <= math.pi
    _assert_symmetric_psd(pose)


@pytest.mark.parametrize("make", LOCALIZERS)
def test_odometry_composes_in_the_robot_frame_and_grows_the_uncertainty(
        make: Make, matcher: ScanMatcher) -> None:
    loc = make(matcher, 1.0, 1.0, math.pi / 2)
    before = np.trace(_cov(loc.pose(0.0, CELL)))
    loc.on_odom(Odom(stamp=0.1, dx=0.5, dy=0.1, dtheta=0.2))
    pose = loc.pose(0.1, CELL)
    # facing +y: forward 0.5 goes up, leftward 0.1 goes to -x
    assert (pose.x, pose.y, pose.theta) == pytest.approx((0.9, 1.5, math.pi / 2 + 0.2))
    assert np.trace(_cov(pose)) > before
    _assert_symmetric_psd(pose)


@pytest.mark.parametrize("make", LOCALIZERS)
def test_a_scan_that_fits_the_map_pulls_the_estimate_to_the_truth(
        make: Make, matcher: ScanMatcher) -> None:
    loc = make(matcher, 1.85, 2.05, 0.32)
    loc.on_odom(Odom(stamp=0.1, dx=0.0, dy=0.0, dtheta=0.0))
    before = np.trace(_cov(loc.pose(0.1, CELL)))
    loc.on_scan(_scan(1.8, 2.1, 0.3))
    pose = loc.pose(0.1, CELL)
    assert (pose.x, pose.y, pose.theta) == pytest.approx((1.8, 2.1, 0.3), abs=0.01)
    assert np.trace(_cov(pose)) < before
    _assert_symmetric_psd(pose)


@pytest.mark.parametrize("make", LOCALIZERS)
def test_a_scan_that_does_not_fit_leaves_the_estimate(make: Make, matcher: ScanMatcher) -> None:
    loc = make(matcher, 2.5, 2.5, 0.0)
    before = loc.pose(0.0, CELL)
    loc.on_scan(_scan(0.8, 0.8, 1.5))  # taken 2.4 m and 86 degrees away from the estimate
    after = loc.pose(0.0, CELL)
    assert (after.x, after.y, after.theta) == (before.x, before.y, before.theta)


@pytest.mark.parametrize("make", LOCALIZERS)
def test_the_covariance_stays_symmetric_psd_over_any_inputs(
        make: Make, matcher: ScanMatcher) -> None:
    rng = np.random.default_rng(0)
    loc = make(matcher, 1.5, 1.5, 0.0)
    truth = np.array([1.5, 1.5, 0.0])
    for i in range(30):
        dx, dth = float(rng.uniform(0.0, 0.05)), float(rng.uniform(-0.2, 0.2))
        loc.on_odom(Odom(stamp=0.05 * i, dx=dx, dy=0.0, dtheta=dth))
        c, s = math.cos(truth[2]), math.sin(truth[2])
        truth = np.array([truth[0] + c * dx, truth[1] + s * dx, truth[2] + dth])
        if i % 5 == 4:
            loc.on_scan(_scan(*truth, stamp=0.05 * i))
        _assert_symmetric_psd(loc.pose(0.05 * i, CELL))

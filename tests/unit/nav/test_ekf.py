import math

import numpy as np
import pytest

from bus.messages import Odom, Scan
from nav.angles import wrap_angle
from nav.ekf import CHI2_3DOF_999, EkfSettings, Localizer, PoseEkf
from nav.landmarks import MapField, ScanMatcher
from tests.fixtures.scans import box_field, scan_from


def test_wrap_angle_range() -> None:
    for a in (-7.0, -math.pi, -1.0, 0.0, 1.0, math.pi, 7.0, 100.0):
        w = wrap_angle(a)
        assert -math.pi < w <= math.pi
        assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-9)
        assert math.isclose(math.sin(w), math.sin(a), abs_tol=1e-9)


def test_predict_composes_in_robot_frame() -> None:
    ekf = PoseEkf(1.0, 2.0, math.pi / 2, np.diag([1e-4, 1e-4, 1e-4]))
    ekf.predict(0.5, 0.1, 0.2)
    x, y, th = ekf.mean
    # Facing +y: forward 0.5 goes up, leftward 0.1 goes to -x.
    assert x == pytest.approx(0.9)
    assert y == pytest.approx(2.5)
    assert th == pytest.approx(math.pi / 2 + 0.2)


def test_predict_grows_covariance_with_motion() -> None:
    ekf = PoseEkf(0.0, 0.0, 0.0, np.diag([1e-6, 1e-6, 1e-6]))
    before = np.trace(ekf.covariance)
    ekf.predict(0.0, 0.0, 0.0)
    still = np.trace(ekf.covariance)
    ekf.predict(1.0, 0.0, 0.5)
    assert still == pytest.approx(before, rel=1e-3)
    assert np.trace(ekf.covariance) > still


def test_update_pulls_towards_measurement_and_shrinks_covariance() -> None:
    ekf = PoseEkf(0.0, 0.0, 0.0, np.diag([0.01, 0.01, 0.01]))
    r = np.diag([0.01, 0.01, 0.01])
    rep = ekf.update_pose(np.array([0.1, -0.1, 0.05]), r)
    assert rep.accepted and not rep.forced
    assert ekf.mean == pytest.approx([0.05, -0.05, 0.025])
    assert np.allclose(ekf.covariance, np.diag([0.005] * 3))


def test_angle_residual_is_wrapped_across_pi() -> None:
    ekf = PoseEkf(0.0, 0.0, math.pi - 0.01, np.diag([1e-3, 1e-3, 1e-3]))
    rep = ekf.update_pose(np.array([0.0, 0.0, -math.pi + 0.01]), np.diag([1e-3] * 3))
    assert rep.accepted
    assert rep.nis == pytest.approx((0.02**2) / 2e-3, rel=1e-6)
    assert abs(abs(ekf.mean[2]) - math.pi) < 0.02


def test_gate_rejects_an_outlier_and_keeps_the_estimate() -> None:
    ekf = PoseEkf(1.0, 1.0, 0.0, np.diag([1e-4, 1e-4, 1e-4]))
    before = ekf.mean
    rep = ekf.update_pose(np.array([1.5, 1.0, 0.0]), np.diag([1e-4] * 3))
    assert not rep.accepted
    assert rep.nis > CHI2_3DOF_999
    assert np.array_equal(ekf.mean, before)


def test_rejection_streak_ends_in_a_forced_relocalisation() -> None:
    ekf = PoseEkf(0.0, 0.0, 0.0, np.diag([1e-4] * 3), EkfSettings(relocalise_after=3))
    z, r = np.array([0.5, 0.0, 0.0]), np.diag([1e-4] * 3)
    reports = [ekf.update_pose(z, r) for _ in range(3)]
    assert [x.accepted for x in reports] == [False, False, True]
    assert reports[-1].forced
    assert ekf.mean[0] > 0.25


def test_map_field_signed_distance() -> None:
    field = box_field()
    f, gx, _gy = field.evaluate(np.array([1.0, 0.6, 0.4]), np.array([2.0, 2.0, 2.0]))
    assert f[0] == pytest.approx(0.5, abs=0.01)  # half a metre from the west wall
    assert f[1] == pytest.approx(0.1, abs=0.01)
    assert f[2] == pytest.approx(-0.1, abs=0.01)  # inside the wall
    assert gx[1] == pytest.approx(1.0, abs=0.05)


def test_matcher_recovers_pose_and_localizer_tracks() -> None:
    field = box_field()
    matcher = ScanMatcher(field)
    ranges = scan_from(field, 1.8, 2.1, 0.3)
    m = matcher.match(ranges, -math.pi, 2 * math.pi / 360, 8.0, np.array([1.9, 2.0, 0.35]))
    assert m is not None
    assert m.pose == pytest.approx([1.8, 2.1, 0.3], abs=0.01)
    assert m.inlier_fraction > 0.9
    loc = Localizer(matcher, 1.85, 2.05, 0.32)
    loc.on_odom(Odom(stamp=0.1, dx=0.0, dy=0.0, dtheta=0.0))
    rep = loc.on_scan(Scan(stamp=0.1, angle_min=-math.pi, angle_increment=2 * math.pi / 360,
                           range_max=8.0, ranges=tuple(ranges.tolist())))
    assert rep is not None and rep.accepted
    pose = loc.pose(0.1, 0.5)
    assert (pose.x, pose.y, pose.theta) == pytest.approx((1.8, 2.1, 0.3), abs=0.01)
    assert pose.cell == (3, 4)
    assert pose.nis is not None


def test_unexplained_points_find_an_obstacle() -> None:
    field = box_field()
    matcher = ScanMatcher(field)
    ranges = scan_from(field, 1.5, 1.5, 0.0)
    ranges[180] = 0.8  # beam straight ahead hits something 0.8 m away that is not a wall
    pts = matcher.unexplained_points(ranges, -math.pi, 2 * math.pi / 360, 8.0,
                                     np.array([1.5, 1.5, 0.0]))
    assert pts.shape == (1, 2)
    assert pts[0] == pytest.approx([2.3, 1.5], abs=1e-6)


def test_bad_map_field_input() -> None:
    from bus.errors import BadInputError

    with pytest.raises(BadInputError, match="must be 2-D"):
        MapField(np.zeros(5, dtype=bool), 0.5)
    with pytest.raises(BadInputError, match="cell_size must be positive"):
        MapField(np.zeros((3, 3), dtype=bool), 0.0)
    with pytest.raises(BadInputError, match="must divide cell_size"):
        MapField(np.zeros((3, 3), dtype=bool), 0.5, resolution=0.3)

"""Latency compensation: the pose predicted over the commands in flight, and scan pairing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bus.messages import Odom, Scan
from nav.controller import BaseLimits, CommandPredictor
from nav.navigator import NavStack


def test_no_delay_predicts_the_estimate_itself() -> None:
    p = CommandPredictor(0, 0.05)
    p.sent(0.5, 1.0)
    pose = np.array([1.0, 2.0, 0.3])
    assert p.predict(pose, 0.5, 1.0) is pose


def test_straight_commands_in_flight_roll_the_pose_forward() -> None:
    p = CommandPredictor(2, 0.05)
    p.sent(0.4, 0.0)
    p.sent(0.4, 0.0)
    out = p.predict(np.array([1.0, 1.0, math.pi / 2]), 0.4, 0.0)
    assert out == pytest.approx([1.0, 1.0 + 2 * 0.4 * 0.05, math.pi / 2])


def test_only_the_last_delay_commands_are_in_flight() -> None:
    p = CommandPredictor(1, 0.05)
    p.sent(0.5, 0.0)
    p.sent(0.0, 0.0)  # the newest replaces the older one
    out = p.predict(np.array([0.0, 0.0, 0.0]), 0.0, 0.0)
    assert out == pytest.approx([0.0, 0.0, 0.0])


def test_the_base_ramps_towards_each_command() -> None:
    limits = BaseLimits(max_accel=1.0, max_alpha=4.0)
    p = CommandPredictor(2, 0.05, limits)
    p.sent(0.0, 2.0)
    p.sent(0.0, 2.0)
    out = p.predict(np.array([0.0, 0.0, 0.0]), 0.0, 0.0)
    # omega ramps 0 -> 0.2 -> 0.4 rad/s (4 rad/s^2 over 50 ms), not straight to 2 rad/s.
    assert out[2] == pytest.approx((0.2 + 0.4) * 0.05)
    assert out[:2] == pytest.approx([0.0, 0.0])


def test_reset_forgets_the_commands_in_flight() -> None:
    p = CommandPredictor(2, 0.05)
    p.sent(0.5, 0.0)
    p.reset()
    pose = np.array([0.5, 0.5, 0.0])
    assert p.predict(pose, 0.0, 0.0) is pose


def test_negative_delay_is_rejected() -> None:
    with pytest.raises(ValueError, match="at least 0 periods"):
        CommandPredictor(-1)


def _stack() -> NavStack:
    free = np.ones((5, 5), dtype=bool)
    free[0, :] = free[-1, :] = free[:, 0] = free[:, -1] = False
    return NavStack(free, 0.5, (2, 2))


def _scan(t: float) -> Scan:
    return Scan(stamp=t, angle_min=-math.pi, angle_increment=2 * math.pi / 8, range_max=4.0,
                ranges=(4.0,) * 8)


def _odom(t: float) -> Odom:
    return Odom(stamp=t, dx=0.0, dy=0.0, dtheta=0.0, dt=0.05)


def test_a_sweep_of_a_later_period_waits_for_its_own_odometry() -> None:
    stack = _stack()
    fused: list[float] = []
    stack.localizer.on_scan = lambda scan: fused.append(scan.stamp)  # type: ignore[method-assign]
    stack.on_scan(_scan(0.10))  # taken early, while period 0.05 is still to be served
    stack.on_odom(_odom(0.05))
    assert fused == []
    stack.on_odom(_odom(0.10))
    assert fused == [0.10]


def test_the_newest_sweep_up_to_the_period_is_fused() -> None:
    stack = _stack()
    fused: list[float] = []
    stack.localizer.on_scan = lambda scan: fused.append(scan.stamp)  # type: ignore[method-assign]
    stack.on_scan(_scan(0.05))
    stack.on_scan(_scan(0.10))
    stack.on_odom(_odom(0.10))
    assert fused == [0.10]


def test_the_bus_node_sets_the_delay_it_compensates() -> None:
    stack = _stack()
    assert stack.predictor.delay == 0
    stack.set_command_delay(2)
    assert stack.predictor.delay == 2

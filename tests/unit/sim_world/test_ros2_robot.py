"""The ROS 2 robot's kept-built messages encode to exactly what bus.ros2.convert's dicts give."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bus.messages import CmdVel, Odom, Scan
from bus.ros2 import convert
from bus.ros2.cdr import CdrError, interfaces
from sim_world.ros2_robot import PeriodMessages
from sim_world.sim_node import _Commands, _drive


def _odoms() -> list[Odom]:
    rng = np.random.default_rng(3)
    return [Odom(stamp=0.05 * k, dx=float(rng.normal(0.01, 0.005)), dy=float(rng.normal(0, 1e-3)),
                 dtheta=float(rng.normal(0.02, 0.01)), dt=0.05 if k % 7 else 0.0,
                 covariance=tuple(float(v) for v in rng.random(9)))
            for k in range(1, 40)]


def test_period_messages_match_the_dict_encoding() -> None:
    types = interfaces()
    out = PeriodMessages(types)
    fast, slow = convert.OdomIntegrator(), convert.OdomIntegrator()
    for odom in _odoms():
        stamp = 1_700_000_000.0 + odom.stamp
        fast.add(odom)
        slow.add(odom)
        assert out.odom_cdr(fast, odom, stamp) == types.encode(
            convert.ODOMETRY, slow.odometry(odom, stamp))
        assert out.tf_cdr(fast, stamp) == types.encode(convert.TF, slow.transform(stamp))
        assert out.clock_cdr(odom.stamp) == types.encode(convert.CLOCK,
                                                         convert.clock_of(odom.stamp))
    for n in (360, 360, 90):  # a new beam count re-sizes the buffer
        ranges = tuple(round(float(r), 3) for r in np.linspace(0.2, 9.5, n))
        scan = Scan(stamp=2.5, angle_min=-math.pi, angle_increment=2 * math.pi / n,
                    range_max=10.0, range_min=0.1, ranges=ranges)
        want = types.encode(convert.LASER_SCAN, convert.laser_scan_of(scan, 7.25))
        assert out.scan_cdr(scan, 7.25) == want
        assert out.scan_cdr(scan, 7.25, np.asarray(ranges, dtype=np.float32)) == want


def test_message_buffer_setters_and_errors() -> None:
    types = interfaces()
    buf = types.buffer("tf2_msgs/msg/TFMessage", {"transforms": [{"child_frame_id": "a"}]})
    set_frame = buf.setter("transforms", 0, "child_frame_id")
    set_x = buf.setter("transforms", 0, "transform", "translation", "x")
    set_x(1.5)
    set_frame("a_longer_name")  # the message grows: sized afresh
    got = types.decode("tf2_msgs/msg/TFMessage", buf.encode())["transforms"][0]
    assert got["child_frame_id"] == "a_longer_name"
    assert got["transform"]["translation"]["x"] == 1.5
    set_frame("b")  # and shrinks
    assert types.decode("tf2_msgs/msg/TFMessage",
                        buf.encode())["transforms"][0]["child_frame_id"] == "b"
    with pytest.raises(CdrError, match="has no field 'nope'"):
        buf.setter("transforms", 0, "nope")
    with pytest.raises(CdrError, match="no item 3"):
        buf.setter("transforms", 3, "child_frame_id")
    with pytest.raises(CdrError, match="no list"):
        buf.setter("transforms", 0, "header", 0, "frame_id")
    set_x("not a number")
    with pytest.raises(CdrError, match="cannot encode tf2_msgs/msg/TFMessage"):
        buf.encode()


class _Sub:
    def take_ready(self) -> list[object]:
        return []


class _Ros:
    def __init__(self, cmd: CmdVel | None) -> None:
        self.cmd = cmd

    def take_commands(self, now: float) -> None:
        pass

    def command(self, now: float) -> CmdVel | None:
        return self.cmd if self.cmd is not None and now - self.cmd.stamp <= 0.5 else None


def test_the_newest_command_drives_each_within_its_watchdog() -> None:
    now = [10.0]
    own = _Commands(_Sub(), lambda: now[0])  # type: ignore[arg-type]
    own.take(CmdVel(stamp=9.9, v=0.1, omega=0.0))  # taken at 10.0
    ros = _Ros(CmdVel(stamp=10.0, v=0.3, omega=0.2))  # taken at 10.0 too: the later one wins
    assert _drive(10.0, own, None, ros, 0.5) == (0.3, 0.2)  # type: ignore[arg-type]
    now[0] = 10.2
    own.take(CmdVel(stamp=10.15, v=0.1, omega=0.0))  # ours is newer now
    assert _drive(10.2, own, None, ros, 0.5) == (0.1, 0.0)  # type: ignore[arg-type]
    assert _drive(10.2, own, None, None, 0.5) == (0.1, 0.0)
    ros.cmd = CmdVel(stamp=10.5, v=0.2, omega=-0.1)  # a Twist taken at 10.5: newest
    assert _drive(10.5, own, None, ros, 0.5) == (0.2, -0.1)  # type: ignore[arg-type]
    assert _drive(10.9, own, None, ros, 0.5) == (0.2, -0.1)  # type: ignore[arg-type]
    assert _drive(11.1, own, None, ros, 0.5) == (0.0, 0.0)  # both watchdogs ran out

"""Our messages as ROS 2 messages and back (bus.ros2.convert), through real CDR."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from bus.messages import (
    Belief,
    CmdVel,
    Odom,
    Request,
    RequestProbability,
    Scan,
    TaskEvent,
    TaskState,
)
from bus.ros2 import convert
from bus.ros2.cdr import interfaces

small = st.floats(-0.3, 0.3, allow_nan=False)


def through_cdr(ros_type: str, msg: dict) -> dict:  # type: ignore[type-arg]
    return interfaces().decode(ros_type, interfaces().encode(ros_type, msg))


@given(st.lists(st.tuples(small, small, small), min_size=1, max_size=20))
def test_odometry_increments_survive_ros2s_poses(steps: list[tuple[float, float, float]]) -> None:
    integ, diff = convert.OdomIntegrator(), convert.OdomDiffer()
    diff.increment(through_cdr(convert.ODOMETRY, integ.odometry(
        Odom(stamp=0.0, dx=0, dy=0, dtheta=0))))
    for k, (dx, dy, dth) in enumerate(steps, start=1):
        odom = Odom(stamp=k * 0.05, dx=dx, dy=dy, dtheta=dth, dt=0.05)
        integ.add(odom)
        back = diff.increment(through_cdr(convert.ODOMETRY, integ.odometry(odom)))
        assert back is not None
        assert math.isclose(back.dx, dx, abs_tol=1e-9)
        assert math.isclose(back.dy, dy, abs_tol=1e-9)
        assert math.isclose(back.dtheta, dth, abs_tol=1e-9)
        assert math.isclose(back.dt, 0.05, abs_tol=1e-6)


def test_scan_round_trip_and_bad_beams() -> None:
    scan = Scan(stamp=2.5, angle_min=-math.pi, angle_increment=math.pi / 2, range_max=8.0,
                ranges=(1.0, 2.0, 8.0, 3.5))
    ros = through_cdr(convert.LASER_SCAN, convert.laser_scan_of(scan))
    assert ros["header"]["frame_id"] == "laser"
    assert math.isclose(ros["angle_max"], -math.pi + 3 * math.pi / 2, rel_tol=1e-6)
    assert convert.scan_of(ros, 2.5).ranges == scan.ranges
    ros["ranges"] = np.array([np.nan, np.inf, -1.0, 2.0], dtype=np.float32)
    assert convert.scan_of(ros, 0.0).ranges == (8.0, 8.0, 8.0, 2.0)


def test_twist_and_cmd_vel() -> None:
    ros = through_cdr(convert.TWIST, convert.twist_of(CmdVel(stamp=1.0, v=0.25, omega=-0.5)))
    assert convert.cmd_vel_of(ros, 3.0) == CmdVel(stamp=3.0, v=0.25, omega=-0.5)


def test_map_is_row_major_from_the_origin() -> None:
    free = np.array([[True, False, True], [False, True, True]])
    grid = through_cdr(convert.OCCUPANCY_GRID, convert.occupancy_grid(free, 0.5, 0.0))
    assert (grid["info"]["width"], grid["info"]["height"]) == (3, 2)
    assert grid["data"].tolist() == [0, 100, 0, 100, 0, 0]


def test_assistant_state_messages_encode() -> None:
    belief = Belief(stamp=1.5, task_id="d1", turn=2,
                    marginals={"item": {"coke": 0.9, "coffee": 0.1}},
                    top=(RequestProbability(request=Request("coke", "room2", "bob"),
                                            probability=0.8),), entropy=0.7)
    ros = through_cdr(convert.BELIEF, convert.belief_of(belief))
    assert ros["top"][0]["request"] == {"item": "coke", "room": "room2", "person": "bob"}
    assert [m["value"] for m in ros["marginals"]] == ["coke", "coffee"]
    event = TaskEvent(stamp=2.0, task_id="d1", state=TaskState.NAVIGATING,
                      request=Request("coke", "room2", "bob"), progress=0.5)
    ros = through_cdr(convert.TASK_EVENT, convert.task_event_of(event))
    assert (ros["state"], ros["has_request"], ros["outcome"]) == ("navigating", True, "")

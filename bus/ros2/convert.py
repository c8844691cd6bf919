"""Our bus messages as ROS 2 messages and back (nested dicts for `bus.ros2.cdr`).

Frames follow REP 105: ``odom`` (the odometry's fixed frame) -> ``base_link`` (the robot) ->
``laser`` (the scanner, on the robot's centre), and ``map`` for the occupancy grid. Our
odometry is an increment in the robot frame (`bus.messages.Odom`); ROS 2's is a pose in the
odom frame: `OdomIntegrator` turns ours into theirs, `OdomDiffer` theirs into ours. Stamps are
seconds on whichever clock the caller runs (simulated time with ``/clock``, the wall clock in
real time).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from bus.messages import Belief, CmdVel, DialogTurn, Odom, Scan, TaskEvent

ODOM_FRAME = "odom"
BASE_FRAME = "base_link"
LASER_FRAME = "laser"
MAP_FRAME = "map"

TWIST = "geometry_msgs/msg/Twist"
LASER_SCAN = "sensor_msgs/msg/LaserScan"
ODOMETRY = "nav_msgs/msg/Odometry"
TF = "tf2_msgs/msg/TFMessage"
OCCUPANCY_GRID = "nav_msgs/msg/OccupancyGrid"
CLOCK = "rosgraph_msgs/msg/Clock"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
BELIEF = "krr_assistant_msgs/msg/Belief"
DIALOG_TURN = "krr_assistant_msgs/msg/DialogTurn"
TASK_EVENT = "krr_assistant_msgs/msg/TaskEvent"


def time_msg(stamp: float) -> dict[str, int]:
    """builtin_interfaces/Time of ``stamp`` seconds."""
    sec = math.floor(stamp)
    nanosec = min(999_999_999, round((stamp - sec) * 1e9))
    return {"sec": int(sec), "nanosec": int(nanosec)}


def seconds(time: Mapping[str, Any]) -> float:
    """Seconds of a builtin_interfaces/Time."""
    return float(time.get("sec", 0)) + float(time.get("nanosec", 0)) * 1e-9


def header(stamp: float, frame: str) -> dict[str, Any]:
    """std_msgs/Header."""
    return {"stamp": time_msg(stamp), "frame_id": frame}


def yaw_quaternion(theta: float) -> dict[str, float]:
    """A rotation of ``theta`` radians about z as a geometry_msgs/Quaternion."""
    return {"x": 0.0, "y": 0.0, "z": math.sin(theta / 2), "w": math.cos(theta / 2)}


def quaternion_yaw(q: Mapping[str, Any]) -> float:
    """The rotation about z of a geometry_msgs/Quaternion, radians."""
    x, y, z, w = (float(q.get(k, 0.0)) for k in ("x", "y", "z", "w"))
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


# --- commands -----------------------------------------------------------------------------

def twist_of(cmd: CmdVel) -> dict[str, Any]:
    """A drive command as geometry_msgs/Twist (ROS 2's carries no stamp)."""
    return {"linear": {"x": cmd.v}, "angular": {"z": cmd.omega}}


def cmd_vel_of(twist: Mapping[str, Any], stamp: float) -> CmdVel:
    """A geometry_msgs/Twist as our drive command, stamped ``stamp`` (when it arrived)."""
    return CmdVel(stamp=stamp, v=float(twist["linear"]["x"]),
                  omega=float(twist["angular"]["z"]))


# --- sensors ------------------------------------------------------------------------------

def laser_scan_of(scan: Scan, stamp: float | None = None,
                  frame: str = LASER_FRAME) -> dict[str, Any]:
    """A sweep as sensor_msgs/LaserScan (beams without a return at ``range_max``, as ours)."""
    n = len(scan.ranges)
    return {
        "header": header(scan.stamp if stamp is None else stamp, frame),
        "angle_min": scan.angle_min,
        "angle_max": scan.angle_min + scan.angle_increment * max(0, n - 1),
        "angle_increment": scan.angle_increment,
        "range_min": scan.range_min,
        "range_max": scan.range_max,
        "ranges": np.asarray(scan.ranges, dtype=np.float32),
    }


def scan_of(msg: Mapping[str, Any], stamp: float) -> Scan:
    """A sensor_msgs/LaserScan as our sweep; NaN, inf and out-of-range beams read range_max."""
    rmax = float(msg["range_max"])
    ranges = np.asarray(msg["ranges"], dtype=np.float64)
    bad = ~np.isfinite(ranges) | (ranges > rmax) | (ranges < float(msg["range_min"]))
    ranges = np.where(bad, rmax, ranges)
    return Scan(stamp=stamp, angle_min=float(msg["angle_min"]),
                angle_increment=float(msg["angle_increment"]), range_max=rmax,
                range_min=float(msg["range_min"]), ranges=tuple(ranges.tolist()))


@dataclass(slots=True)
class OdomIntegrator:
    """Our odometry increments summed into ROS 2's odometry pose (odom -> base_link)."""

    x: float = 0.0
    y: float = 0.0
    theta: float = 0.0

    def add(self, odom: Odom) -> None:
        """Apply one increment (robot frame at its start) to the pose."""
        c, s = math.cos(self.theta), math.sin(self.theta)
        self.x += c * odom.dx - s * odom.dy
        self.y += s * odom.dx + c * odom.dy
        self.theta = math.atan2(math.sin(self.theta + odom.dtheta),
                                math.cos(self.theta + odom.dtheta))

    def odometry(self, odom: Odom, stamp: float | None = None) -> dict[str, Any]:
        """nav_msgs/Odometry after ``odom`` was added: pose, and the increment's speeds."""
        dt = odom.dt if odom.dt > 0 else 0.0
        cov = np.zeros(36)
        # (x, y, yaw) of our 3x3 into ROS's 6x6 (x, y, z, roll, pitch, yaw), row-major.
        for i, a in enumerate((0, 1, 5)):
            for j, b in enumerate((0, 1, 5)):
                cov[a * 6 + b] = odom.covariance[i * 3 + j]
        return {
            "header": header(odom.stamp if stamp is None else stamp, ODOM_FRAME),
            "child_frame_id": BASE_FRAME,
            "pose": {"pose": {"position": {"x": self.x, "y": self.y},
                              "orientation": yaw_quaternion(self.theta)},
                     "covariance": cov},
            "twist": {"twist": {"linear": {"x": odom.dx / dt if dt else 0.0,
                                           "y": odom.dy / dt if dt else 0.0},
                                "angular": {"z": odom.dtheta / dt if dt else 0.0}}},
        }

    def transform(self, stamp: float) -> dict[str, Any]:
        """tf2_msgs/TFMessage with the odom -> base_link transform."""
        return {"transforms": [{
            "header": header(stamp, ODOM_FRAME), "child_frame_id": BASE_FRAME,
            "transform": {"translation": {"x": self.x, "y": self.y},
                          "rotation": yaw_quaternion(self.theta)}}]}


@dataclass(slots=True)
class OdomDiffer:
    """ROS 2's odometry poses turned back into our increments (the first gives none)."""

    last: tuple[float, float, float, float] | None = None

    def increment(self, msg: Mapping[str, Any]) -> Odom | None:
        """The increment since the previous message, in the robot frame at its start."""
        stamp = seconds(msg["header"]["stamp"])
        pose = msg["pose"]["pose"]
        x, y = float(pose["position"]["x"]), float(pose["position"]["y"])
        theta = quaternion_yaw(pose["orientation"])
        prev, self.last = self.last, (stamp, x, y, theta)
        if prev is None:
            return None
        t0, x0, y0, th0 = prev
        c, s = math.cos(th0), math.sin(th0)
        ddx, ddy = x - x0, y - y0
        dtheta = math.atan2(math.sin(theta - th0), math.cos(theta - th0))
        return Odom(stamp=stamp, dx=c * ddx + s * ddy, dy=-s * ddx + c * ddy, dtheta=dtheta,
                    dt=max(0.0, stamp - t0))


def static_laser_transform(stamp: float) -> dict[str, Any]:
    """tf2_msgs/TFMessage with base_link -> laser (the scanner sits on the robot's centre)."""
    return {"transforms": [{
        "header": header(stamp, BASE_FRAME), "child_frame_id": LASER_FRAME,
        "transform": {"translation": {}, "rotation": yaw_quaternion(0.0)}}]}


def occupancy_grid(free: np.ndarray, cell_size: float, stamp: float) -> dict[str, Any]:
    """nav_msgs/OccupancyGrid of a free mask (row y, column x; y up), 0 free, 100 occupied."""
    h, w = free.shape
    data = np.where(free, 0, 100).astype(np.int8).reshape(-1)  # row-major from (0, 0), y up
    return {
        "header": header(stamp, MAP_FRAME),
        "info": {"map_load_time": time_msg(stamp), "resolution": cell_size,
                 "width": w, "height": h,
                 "origin": {"position": {}, "orientation": yaw_quaternion(0.0)}},
        "data": data,
    }


def clock_of(stamp: float) -> dict[str, Any]:
    """rosgraph_msgs/Clock."""
    return {"clock": time_msg(stamp)}


def pose_stamped(x: float, y: float, theta: float, stamp: float,
                 frame: str = MAP_FRAME) -> dict[str, Any]:
    """geometry_msgs/PoseStamped in the plane."""
    return {"header": header(stamp, frame),
            "pose": {"position": {"x": x, "y": y}, "orientation": yaw_quaternion(theta)}}


# --- the assistant's own state (krr_assistant_msgs) -------------------------------------------

def _slot_values(marginals: Mapping[str, Mapping[str, float]]) -> list[dict[str, Any]]:
    return [{"slot": slot, "value": value, "probability": p}
            for slot, values in marginals.items() for value, p in values.items()]


def _request(request: Sequence[str]) -> dict[str, str]:
    item, room, person = request
    return {"item": item, "room": room, "person": person}


def belief_of(msg: Belief) -> dict[str, Any]:
    """krr_assistant_msgs/Belief."""
    return {"stamp": time_msg(msg.stamp), "task_id": msg.task_id, "turn": msg.turn,
            "marginals": _slot_values(msg.marginals),
            "top": [{"request": _request(rp.request), "probability": rp.probability}
                    for rp in msg.top],
            "entropy": msg.entropy}


def dialog_turn_of(msg: DialogTurn) -> dict[str, Any]:
    """krr_assistant_msgs/DialogTurn."""
    return {"stamp": time_msg(msg.stamp), "task_id": msg.task_id, "turn": msg.turn,
            "heard": msg.heard, "confidence": msg.confidence, "observation": msg.observation,
            "action": msg.action, "utterance": msg.utterance,
            "slots": [{"slot": s, "value": v, "probability": 1.0}
                      for s, v in msg.slots.items()]}


def task_event_of(msg: TaskEvent) -> dict[str, Any]:
    """krr_assistant_msgs/TaskEvent."""
    return {"stamp": time_msg(msg.stamp), "task_id": msg.task_id, "state": msg.state.value,
            "has_request": msg.request is not None,
            "request": _request(msg.request) if msg.request is not None else {},
            "progress": msg.progress,
            "outcome": msg.outcome.value if msg.outcome is not None else "",
            "message": msg.message}

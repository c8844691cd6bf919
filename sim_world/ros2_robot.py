"""The simulated robot as a ROS 2 robot: its sensors on ROS 2 topics, its base on ``/cmd_vel``.

One ROS 2 node (`bus.ros2.node.Ros2Node`, default name ``krr_sim``) beside the simulator's own
keys, speaking what a ROS 2 base driver and its lidar driver speak (REP 105 frames):

=============  ==========================  ==================  ===================================
topic          type                        QoS                 when
=============  ==========================  ==================  ===================================
``/scan``      sensor_msgs/LaserScan       default             each sweep, frame ``laser``
``/odom``      nav_msgs/Odometry           default             each control period, odom->base_link
``/tf``        tf2_msgs/TFMessage          default             each control period, odom->base_link
``/tf_static`` tf2_msgs/TFMessage          transient local     once, base_link->laser
``/map``       nav_msgs/OccupancyGrid      transient local     once, from the map's free cells
``/clock``     rosgraph_msgs/Clock         default             each control period, simulated time
``/cmd_vel``   geometry_msgs/Twist         default (taken)     drives the base
=============  ==========================  ==================  ===================================

Stamps. Simulated seconds when the world runs as fast as it can (then ``/clock`` carries them,
for nodes with ``use_sim_time``); with ``realtime``, the epoch time: simulated seconds plus the
epoch time at `begin` (no ``/clock``, as on a real robot).

Commands. A Twist carries no stamp: each one is stamped with the simulated time it was taken
at, and drives until a newer command replaces it or until `Ros2RobotSettings.command_timeout`
simulated seconds pass without one (the watchdog of ROS 2 base drivers: a dead controller
does not leave the robot driving). A sample that is not a Twist (another type on the topic,
no attachment, bad CDR) is dropped by the node with one log line and the robot keeps going.

Cost. The simulator publishes through this module on its own loop, so everything here is
paid out of its real-time factor: the map and the static transform are built once, and the
messages of every period (clock, scan, odometry, transform) are each kept in a
`bus.ros2.cdr.MessageBuffer` whose changing values are set in place before each encode,
instead of being built anew from dicts (`PeriodMessages`; tests hold its bytes equal to
`bus.ros2.convert`'s).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from bus.messages import CmdVel, Odom, Scan
from bus.protocols import WireBus
from bus.ros2 import convert
from bus.ros2.cdr import Interfaces, MessageBuffer
from bus.ros2.node import Log, Ros2Node, Ros2Publisher, Ros2Subscription
from bus.ros2.wire import DEFAULT_QOS, LATCHED_QOS, KeyStyle


@dataclass(frozen=True, slots=True)
class Ros2RobotSettings:
    """How the simulated robot appears on ROS 2."""

    domain: int = 0
    """ROS domain id (``ROS_DOMAIN_ID``)."""
    keys: KeyStyle = KeyStyle.RMW_ZENOH
    """rmw_zenoh's keys, or zenoh-bridge-ros2dds's bare topic names."""
    node: str = "krr_sim"
    """The node's name."""
    namespace: str = ""
    """The node's namespace (topics stay absolute: ``/scan``, ``/odom``, ...)."""
    realtime: bool = False
    """Stamp with the epoch time and publish no ``/clock`` (False: simulated time, ``/clock``)."""
    command_timeout: float = 0.5
    """Simulated seconds a Twist drives without a newer one (the base's watchdog)."""


@dataclass(frozen=True, slots=True)
class _Publishers:
    scan: Ros2Publisher
    odom: Ros2Publisher
    tf: Ros2Publisher
    tf_static: Ros2Publisher
    map: Ros2Publisher
    clock: Ros2Publisher | None


_COVARIANCE_INDEX = np.array([0, 1, 5, 6, 7, 11, 30, 31, 35])
"""Where our (x, y, yaw) 3x3 covariance goes in ROS's 6x6 (x, y, z, roll, pitch, yaw)."""


def _time_setters(buf: MessageBuffer, *path: str | int
                  ) -> tuple[Callable[[int], None], Callable[[int], None]]:
    return buf.setter(*path, "sec"), buf.setter(*path, "nanosec")


class PeriodMessages:
    """The messages of every period, kept built: the values that change are set, then encoded.

    Each ``*_cdr`` method gives the bytes `bus.ros2.convert` would give for the same input
    (tests/unit/sim_world/test_ros2_robot.py holds them equal). The stamp's split into
    seconds and nanoseconds, and the heading's quaternion, are worked out once for all the
    messages of a period.
    """

    def __init__(self, types: Interfaces) -> None:
        self.clock = types.buffer(convert.CLOCK)
        self._clock_sec, self._clock_ns = _time_setters(self.clock, "clock")
        self.scan = types.buffer(convert.LASER_SCAN,
                                 {"header": {"frame_id": convert.LASER_FRAME}})
        s = self.scan.setter
        self._scan_sec, self._scan_ns = _time_setters(self.scan, "header", "stamp")
        self._scan_geometry = (s("angle_min"), s("angle_max"), s("angle_increment"),
                               s("range_min"), s("range_max"))
        self._scan_ranges = s("ranges")
        self.odom = types.buffer(convert.ODOMETRY, {
            "header": {"frame_id": convert.ODOM_FRAME}, "child_frame_id": convert.BASE_FRAME})
        o = self.odom.setter
        self._odom_sec, self._odom_ns = _time_setters(self.odom, "header", "stamp")
        self._odom_x, self._odom_y = (o("pose", "pose", "position", "x"),
                                      o("pose", "pose", "position", "y"))
        self._odom_qz, self._odom_qw = (o("pose", "pose", "orientation", "z"),
                                        o("pose", "pose", "orientation", "w"))
        self._odom_covariance = o("pose", "covariance")
        self._odom_vx, self._odom_vy, self._odom_wz = (
            o("twist", "twist", "linear", "x"), o("twist", "twist", "linear", "y"),
            o("twist", "twist", "angular", "z"))
        self._covariance = np.zeros(36)
        self.tf = types.buffer(convert.TF, convert.OdomIntegrator().transform(0.0))
        t = self.tf.setter
        self._tf_sec, self._tf_ns = _time_setters(self.tf, "transforms", 0, "header", "stamp")
        self._tf_x, self._tf_y = (t("transforms", 0, "transform", "translation", "x"),
                                  t("transforms", 0, "transform", "translation", "y"))
        self._tf_qz, self._tf_qw = (t("transforms", 0, "transform", "rotation", "z"),
                                    t("transforms", 0, "transform", "rotation", "w"))
        self._stamp = (math.nan, 0, 0)
        self._heading = (math.nan, 0.0, 1.0)

    def _time(self, stamp: float) -> tuple[int, int]:
        if stamp != self._stamp[0]:
            t = convert.time_msg(stamp)
            self._stamp = (stamp, t["sec"], t["nanosec"])
        return self._stamp[1], self._stamp[2]

    def _quaternion(self, theta: float) -> tuple[float, float]:
        if theta != self._heading[0]:
            self._heading = (theta, math.sin(theta / 2), math.cos(theta / 2))
        return self._heading[1], self._heading[2]

    def clock_cdr(self, stamp: float) -> bytes:
        """rosgraph_msgs/Clock (`convert.clock_of`)."""
        sec, ns = self._time(stamp)
        self._clock_sec(sec)
        self._clock_ns(ns)
        return self.clock.encode()

    def scan_cdr(self, scan: Scan, stamp: float, ranges: np.ndarray | None = None) -> bytes:
        """sensor_msgs/LaserScan (`convert.laser_scan_of`); ``ranges``: scan.ranges as float32."""
        n = len(scan.ranges)
        sec, ns = self._time(stamp)
        self._scan_sec(sec)
        self._scan_ns(ns)
        values = (scan.angle_min, scan.angle_min + scan.angle_increment * max(0, n - 1),
                  scan.angle_increment, scan.range_min, scan.range_max)
        for set_value, value in zip(self._scan_geometry, values, strict=True):
            set_value(value)
        self._scan_ranges(np.fromiter(scan.ranges, dtype=np.float32, count=n)
                          if ranges is None else ranges)
        return self.scan.encode()

    def odom_cdr(self, pose: convert.OdomIntegrator, odom: Odom, stamp: float) -> bytes:
        """nav_msgs/Odometry after ``odom`` was added to ``pose`` (`OdomIntegrator.odometry`)."""
        sec, ns = self._time(stamp)
        self._odom_sec(sec)
        self._odom_ns(ns)
        qz, qw = self._quaternion(pose.theta)
        self._odom_x(pose.x)
        self._odom_y(pose.y)
        self._odom_qz(qz)
        self._odom_qw(qw)
        self._covariance[_COVARIANCE_INDEX] = odom.covariance
        self._odom_covariance(self._covariance)
        dt = odom.dt
        if dt > 0:
            self._odom_vx(odom.dx / dt)
            self._odom_vy(odom.dy / dt)
            self._odom_wz(odom.dtheta / dt)
        else:
            self._odom_vx(0.0)
            self._odom_vy(0.0)
            self._odom_wz(0.0)
        return self.odom.encode()

    def tf_cdr(self, pose: convert.OdomIntegrator, stamp: float) -> bytes:
        """tf2_msgs/TFMessage with odom -> base_link (`OdomIntegrator.transform`)."""
        sec, ns = self._time(stamp)
        self._tf_sec(sec)
        self._tf_ns(ns)
        qz, qw = self._quaternion(pose.theta)
        self._tf_x(pose.x)
        self._tf_y(pose.y)
        self._tf_qz(qz)
        self._tf_qw(qw)
        return self.tf.encode()


class Ros2Robot:
    """The ROS 2 side of the simulator: `begin` once, `publish` each period, `command` to drive.

    Build it with `open` (it announces every entity before returning, so a ROS 2 graph sees
    the robot whole) and `close` it when the simulator stops.
    """

    def __init__(self, node: Ros2Node, pubs: _Publishers, cmd_vel: Ros2Subscription,
                 free: np.ndarray, cell_size: float, settings: Ros2RobotSettings,
                 epoch_clock: Callable[[], float]) -> None:
        self.node = node
        self.settings = settings
        self.publishers = pubs
        """The node's publishers, by topic."""
        self._cmd_vel = cmd_vel
        self._free = free
        self._cell_size = cell_size
        self._epoch_clock = epoch_clock
        self._offset = 0.0
        self._pose = convert.OdomIntegrator()
        self.messages = PeriodMessages(node.types)
        """The messages of every period, kept built (what `publish` encodes)."""
        self.latest: CmdVel | None = None
        """The newest Twist taken, stamped with the simulated time it was taken at."""
        self.commands = 0
        """Twists taken so far."""

    @classmethod
    async def open(cls, bus: WireBus, free: np.ndarray, cell_size: float,
                   settings: Ros2RobotSettings | None = None, *, log: Log | None = None,
                   epoch_clock: Callable[[], float] = time.time) -> Ros2Robot:
        """Start the node with its publishers and its ``/cmd_vel`` subscription.

        Args:
            bus: The zenoh bus the simulator is on.
            free: The map's free mask (row y, column x; y up), for ``/map``.
            cell_size: Metres per cell.
            settings: Domain, key style, node name, clock.
            log: Where the node's lines go (default: stderr).
            epoch_clock: Seconds since the epoch, read once at `begin` in real time.
        """
        st = settings or Ros2RobotSettings()
        kwargs: dict[str, Any] = {"log": log} if log is not None else {}
        node = Ros2Node(bus, st.node, namespace=st.namespace, domain=st.domain, style=st.keys,
                        **kwargs)
        await node.start()
        try:
            pubs = _Publishers(
                scan=await node.publisher("/scan", convert.LASER_SCAN, DEFAULT_QOS),
                odom=await node.publisher("/odom", convert.ODOMETRY, DEFAULT_QOS),
                tf=await node.publisher("/tf", convert.TF, DEFAULT_QOS),
                tf_static=await node.publisher("/tf_static", convert.TF, LATCHED_QOS),
                map=await node.publisher("/map", convert.OCCUPANCY_GRID, LATCHED_QOS),
                clock=(None if st.realtime
                       else await node.publisher("/clock", convert.CLOCK, DEFAULT_QOS)))
            cmd_vel = await node.subscription("/cmd_vel", convert.TWIST, DEFAULT_QOS)
        except BaseException:
            await node.close()
            raise
        return cls(node, pubs, cmd_vel, free, cell_size, st, epoch_clock)

    @property
    def dropped(self) -> int:
        """Samples on ``/cmd_vel`` dropped as not a Twist of ours to take."""
        return self._cmd_vel.dropped_bad

    def stamp(self, sim_time: float) -> float:
        """The ROS stamp of a simulated time (seconds)."""
        return sim_time + self._offset

    def begin(self, sim_time: float) -> None:
        """Fix the clock (the epoch offset in real time) and publish ``/map`` and ``/tf_static``."""
        if self.settings.realtime:
            self._offset = self._epoch_clock() - sim_time
        now = self.stamp(sim_time)
        self.publishers.map.publish(convert.occupancy_grid(self._free, self._cell_size, now))
        self.publishers.tf_static.publish(convert.static_laser_transform(now))
        if self.publishers.clock is not None:
            self.publishers.clock.publish(convert.clock_of(sim_time))

    def publish(self, odom: Odom, scan: Scan | None, ranges: np.ndarray | None = None) -> None:
        """One control period: ``/clock``, then the scan (when a sweep ended), odometry, tf.

        ``ranges``: the scan's ranges as a float32 array when the caller has them (no copy).
        """
        if self.publishers.clock is not None:
            self.publishers.clock.publish_cdr(self.messages.clock_cdr(odom.stamp))
        if scan is not None:
            self.publish_scan(scan, ranges)
        self.publish_odom(odom)
        self.publishers.tf.publish_cdr(self.messages.tf_cdr(self._pose, self.stamp(odom.stamp)))

    def publish_scan(self, scan: Scan, ranges: np.ndarray | None = None) -> None:
        """Publish one sweep on ``/scan``."""
        self.publishers.scan.publish_cdr(self.messages.scan_cdr(scan, self.stamp(scan.stamp),
                                                            ranges))

    def publish_odom(self, odom: Odom) -> None:
        """Add one increment to the pose and publish it on ``/odom`` (not ``/tf``)."""
        self._pose.add(odom)
        self.publishers.odom.publish_cdr(self.messages.odom_cdr(self._pose, odom,
                                                            self.stamp(odom.stamp)))

    def take_commands(self, sim_time: float) -> None:
        """Take every Twist that has arrived (without waiting), stamped ``sim_time``."""
        for msg in self._cmd_vel.take_ready():
            self.latest = convert.cmd_vel_of(msg.message, sim_time)
            self.commands += 1

    def command(self, sim_time: float) -> CmdVel | None:
        """The Twist that drives now, or None once the watchdog has run out (or none came)."""
        latest = self.latest
        if latest is None or sim_time - latest.stamp > self.settings.command_timeout:
            return None
        return latest

    async def close(self) -> None:
        """Withdraw the node and all its entities."""
        await self.node.close()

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
paid out of its real-time factor: the map, the static transform and the constant parts of
each message are built once, and a scan's ranges go to the encoder as one float32 array.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from bus.messages import CmdVel, Odom, Scan
from bus.protocols import WireBus
from bus.ros2 import convert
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
        self._pubs = pubs
        self._cmd_vel = cmd_vel
        self._free = free
        self._cell_size = cell_size
        self._epoch_clock = epoch_clock
        self._offset = 0.0
        self._pose = convert.OdomIntegrator()
        self._scan_frame: dict[str, Any] | None = None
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
        self._pubs.map.publish(convert.occupancy_grid(self._free, self._cell_size, now))
        self._pubs.tf_static.publish(convert.static_laser_transform(now))
        if self._pubs.clock is not None:
            self._pubs.clock.publish(convert.clock_of(sim_time))

    def publish(self, odom: Odom, scan: Scan | None) -> None:
        """One control period: ``/clock``, then the scan (when a sweep ended), odometry, tf."""
        now = self.stamp(odom.stamp)
        if self._pubs.clock is not None:
            self._pubs.clock.publish(convert.clock_of(odom.stamp))
        if scan is not None:
            self._pubs.scan.publish(self._laser_scan(scan, now))
        self._pose.add(odom)
        self._pubs.odom.publish(self._pose.odometry(odom, now))
        self._pubs.tf.publish(self._pose.transform(now))

    def _laser_scan(self, scan: Scan, stamp: float) -> dict[str, Any]:
        """The LaserScan of a sweep; the fields a lidar never changes are built once."""
        fixed = self._scan_frame
        if fixed is None or len(fixed["ranges"]) != len(scan.ranges):
            fixed = self._scan_frame = convert.laser_scan_of(scan)
        msg = dict(fixed)
        msg["header"] = convert.header(stamp, convert.LASER_FRAME)
        msg["ranges"] = np.fromiter(scan.ranges, dtype=np.float32, count=len(scan.ranges))
        return msg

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

"""`krr-assistant sim`: the pybullet office on the bus (its own process), optionally a demo tour.

Builds the world from the map (``--map``, default office; ``--br`` sets every blocking area's
rate), joins the zenoh bus (loopback hub scheme by default, ``--zenoh-config``/``--connect`` to
change it) and runs `sim_world.sim_node.run_sim_node` until Ctrl-C, which stops it within a
control period and closes the session. ``--ros2`` makes the robot a ROS 2 robot too
(`sim_world.ros2_robot`: ``/scan``, ``/odom``, ``/tf``, ``/tf_static``, ``/map``, ``/clock``
unless ``--realtime``; it obeys ``/cmd_vel``), beside the bus keys, which stay. ``--demo``
also runs the navigation stack in this process and drives a tour (the shop, then each room
and back, over and over), so ``sim --demo`` plus ``monitor`` show a robot moving through the
office on a machine without a display.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from assistant.commands import stop_on_signals
from assistant.seeds import Streams
from assistant.settings import (
    CommonSettings,
    Ros2Settings,
    add_bus_options,
    add_common_options,
    add_ros2_options,
)
from assistant.watch.recorder import RecorderProcess
from bus.config import ZenohConfig
from bus.errors import BadInputError
from bus.keys import Keys
from bus.messages import NavGoal, NavResult
from bus.protocols import Transport
from bus.ros2.wire import KeyStyle
from bus.zenoh_transport import ZenohTransport
from nav.navigator import NavStack
from nav.node import run_nav_node
from sim_world.map_model import SHOP
from sim_world.office_map import OfficeMap, load_map

if TYPE_CHECKING:  # the world imports pybullet: only when the command runs, not for --help
    from sim_world.ros2_robot import Ros2Robot
    from sim_world.sim_node import SimNodeSettings, SimStats
    from sim_world.world import OfficeWorld


def add_parser(sub: Any) -> None:
    """Register `sim` on the top-level sub-parsers."""
    p = sub.add_parser(
        "sim",
        help="the pybullet office alone, publishing on the bus (--demo drives a tour)",
        description="Run the pybullet office (walls from the map, the robot with its lidar and "
        "odometry, walkers in the blocking areas) and publish sim/clock, sim/scan, sim/odom, "
        "sim/truth and sim/walkers; drive the robot with cmd_vel. Headless unless --gui. "
        "Ctrl-C stops it.",
    )
    p.add_argument("--gui", action="store_true", help="open the pybullet window (scan drawn)")
    p.add_argument("--realtime", action="store_true",
                   help="keep to the wall clock (default: as fast as possible, lock-stepped "
                        "with the controller)")
    p.add_argument("--br", type=float, metavar="P", help="blocking rate of every blocking area")
    p.add_argument("--robot", metavar="ID", default="robot1", help="robot id (default: robot1)")
    add_bus_options(p)
    add_ros2_options(p, what="also be a ROS 2 robot: publish /scan, /odom, /tf, /tf_static, "
                             "/map and (unless --realtime) /clock, obey /cmd_vel")
    p.add_argument("--demo", action="store_true",
                   help="also run navigation here and drive a tour: shop -> each room -> shop")
    p.add_argument("--record", metavar="FILE.mcap",
                   help="record the run (a `monitor --record` process beside the simulator)")
    p.add_argument("--record-ros2", metavar="DIR",
                   help="record the run's ROS 2 topics to DIR, a new rosbag2 folder for "
                        "`ros2 bag play` (a `monitor --record-ros2` process beside it)")
    p.add_argument("--sim-time", type=float, metavar="S",
                   help="stop after S simulated seconds (default: run until Ctrl-C)")
    add_common_options(p)
    p.set_defaults(func=run)


_NO_ROS2 = Ros2Settings(enabled=False, domain=0, keys=KeyStyle.RMW_ZENOH)


@dataclass(frozen=True, slots=True)
class SimSettings:
    """What `sim` is told, validated once from the command line."""

    common: CommonSettings
    """The options every command takes."""
    gui: bool
    """Open the pybullet window (the scan drawn)."""
    realtime: bool
    """Keep to the wall clock (False: as fast as possible, lock-stepped with the controller)."""
    br: float | None
    """Blocking rate of every blocking area, in [0, 1] (None: the map's)."""
    robot: str
    """Robot id on the bus."""
    zenoh_config: str | None
    """A zenoh JSON5 config file (overrides `connect`)."""
    connect: tuple[str, ...]
    """Zenoh endpoints to connect to (none: the loopback hub scheme)."""
    demo: bool
    """Also run navigation here and drive a tour: shop -> each room -> shop."""
    sim_time: float | None
    """Stop after this many simulated seconds, positive (None: run until Ctrl-C)."""
    client: bool = False
    """Join as a zenoh client of the `connect` endpoints (``--client``)."""
    ros2: Ros2Settings = _NO_ROS2
    """Whether to be a ROS 2 robot too, on which domain and keys (``--ros2``)."""

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> SimSettings:
        """The settings of the parsed command line of `sim`.

        Raises:
            BadInputError: A value out of range (one line naming the option).
        """
        common = CommonSettings.from_args(args)
        if args.br is not None and not 0.0 <= args.br <= 1.0:
            raise BadInputError(f"--br must be in [0, 1], not {args.br}")
        if args.sim_time is not None and not (args.sim_time > 0
                                              and math.isfinite(args.sim_time)):
            raise BadInputError(f"--sim-time must be a positive number of seconds, not "
                                f"{args.sim_time}")
        return cls(common=common, gui=bool(args.gui), realtime=bool(args.realtime), br=args.br,
                   robot=args.robot, zenoh_config=args.zenoh_config,
                   connect=tuple(args.connect), demo=bool(args.demo), sim_time=args.sim_time,
                   client=bool(args.client), ros2=Ros2Settings.from_args(args))


def run(args: argparse.Namespace) -> int:
    """Run the simulator until Ctrl-C or --sim-time."""
    settings = SimSettings.from_args(args)
    keys = Keys(settings.robot)
    office = load_map(settings.common.map_path)
    if settings.br is not None:
        office = office.with_blocking_rate(settings.br)
    from sim_world.sim_node import SimNodeSettings
    from sim_world.world import OfficeWorld

    config = ZenohConfig.from_options(settings.zenoh_config, list(settings.connect),
                                      client=settings.client)
    node = SimNodeSettings(realtime=settings.realtime, max_sim_time=settings.sim_time)
    world = OfficeWorld(office, Streams.from_seed(settings.common.seed).world, gui=settings.gui)
    try:
        with contextlib.ExitStack() as stack:
            record, bag = getattr(args, "record", None), getattr(args, "record_ros2", None)
            if record or bag:
                stack.enter_context(RecorderProcess(
                    Path(record) if record else None, settings.robot,
                    RecorderProcess.bus_args(settings.zenoh_config, settings.connect,
                                             settings.client),
                    Path(bag) if bag else None,
                    RecorderProcess.ros2_args(getattr(args, "ros_domain", None),
                                              getattr(args, "ros2_keys", None))))
            stats = asyncio.run(_main(world, office, keys, config, node, settings))
    finally:
        world.close()
    line = (f"sim: stopped after {stats.sim_time:.1f} simulated s in {stats.wall_time:.1f} s "
            f"(x{stats.real_time_factor:.1f} real time)")
    if settings.common.json:
        print(json.dumps({"event": "stopped", "sim_time": stats.sim_time,
                          "wall_time": stats.wall_time, "periods": stats.periods}))
    else:
        print(line, file=sys.stderr)
    return 0


async def _main(world: OfficeWorld, office: OfficeMap, keys: Keys, config: ZenohConfig,
                node: SimNodeSettings, settings: SimSettings) -> SimStats:
    demo, as_json, ros2 = settings.demo, settings.common.json, settings.ros2
    ros_note = (f"; ROS 2 robot on domain {ros2.domain}"
                + ("" if ros2.keys is KeyStyle.RMW_ZENOH else f" ({ros2.keys.value} keys)")
                if ros2.enabled else "")
    stop = stop_on_signals()

    def started() -> None:
        mode = ("GUI" if settings.gui else "headless") + (", real time" if node.realtime
                                                      else ", as fast as possible")
        if as_json:
            print(json.dumps({"event": "started", "map": office.name, "robot": keys.robot,
                              "bus": config.describe(), "demo": demo, "gui": settings.gui,
                              "realtime": node.realtime,
                              "ros2": ros2.domain if ros2.enabled else None}), flush=True)
        else:
            print(f"sim: map {office.name} ({office.width}x{office.height}, "
                  f"{office.cell_size:g} m cells) as {keys.robot} on {config.describe()}; "
                  f"{mode}{'; demo tour' if demo else ''}{ros_note} (Ctrl-C stops)", flush=True)

    from sim_world.sim_node import run_sim_node

    async with await ZenohTransport.open(config) as bus:
        tasks: list[asyncio.Task[Any]] = []
        ros = await _open_ros2(bus, office, settings.ros2, node.realtime)
        if demo:
            tasks += _start_demo(bus, office, keys, stop)
        try:
            stats = await run_sim_node(bus, keys, world, node, stop, on_start=started, ros=ros)
        finally:
            stop.set()
            if ros is not None:
                await ros.close()
            for task in tasks:
                task.cancel()
            for task in tasks:
                with contextlib.suppress(asyncio.CancelledError):
                    await task
    return stats


async def _open_ros2(bus: ZenohTransport, office: OfficeMap, ros2: Ros2Settings,
                     realtime: bool) -> Ros2Robot | None:
    if not ros2.enabled:
        return None
    from sim_world.ros2_robot import Ros2Robot, Ros2RobotSettings

    return await Ros2Robot.open(bus, office.free, office.cell_size, Ros2RobotSettings(
        domain=ros2.domain, keys=ros2.keys, realtime=realtime))


def _start_demo(bus: Transport, office: OfficeMap, keys: Keys, stop: asyncio.Event
                ) -> list[asyncio.Task[Any]]:
    regions = office.anchors()
    stack = NavStack(office.free, office.cell_size, office.shop.anchor, regions)
    nav = asyncio.create_task(run_nav_node(bus, keys, stack, stop), name="demo-nav")

    async def tour() -> None:
        results = bus.subscribe(keys.nav_result, expected=NavResult)
        await bus.wait_for_subscribers(keys.nav_goal, 5.0)
        n = 0
        while not stop.is_set():
            for room in office.rooms:
                for goal in (room, SHOP):
                    n += 1
                    await bus.publish(keys.nav_goal, NavGoal(stamp=0.0, task_id=f"demo{n}",
                                                             goal=goal))
                    async for _key, msg in results:
                        if isinstance(msg, NavResult) and msg.task_id == f"demo{n}":
                            break

    return [nav, asyncio.create_task(tour(), name="demo-tour")]

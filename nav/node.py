"""The navigation node: a `NavStack` served on the bus, driving a robot through a `RobotLink`.

`run_nav_node` subscribes ``nav/goal``, publishes ``pose``, ``nav/move`` and ``nav/result``,
holds ``alive/nav``, and drives a robot through a `nav.protocols.RobotLink`: by default
`BusRobotLink`, our simulator's ``sim/odom``, ``sim/scan`` and ``cmd_vel`` (stamped with the
odometry it answers, so a lock-stepped simulator knows it is answered). That simulator drives
with each answer `COMMAND_LAG_PERIODS` periods late (so the two processes run in parallel);
the stack compensates by controlling on the pose predicted for when the command takes effect
(`nav.controller.CommandPredictor`). A robot that drives each command as it arrives (a ROS 2
base in real time) has no such lag: its link is served with ``command_delay=0``.
"""

from __future__ import annotations

import asyncio
import contextlib
import gc

from bus.keys import Keys
from bus.messages import COMMAND_LAG_PERIODS, CmdVel, NavGoal, Odom, Scan
from bus.protocols import Subscription, Transport
from nav.navigator import NavStack
from nav.protocols import RobotLink


class BusRobotLink:
    """Our simulator on the bus: ``sim/odom`` and ``sim/scan`` in, ``cmd_vel`` out.

    Only those two are subscribed (truth, clock and walkers are not for steering, so they do
    not cross to this process for nothing).
    """

    def __init__(self, transport: Transport, keys: Keys) -> None:
        self.transport = transport
        self.keys = keys
        self._odoms: Subscription = transport.subscribe(keys.odom, expected=Odom, maxsize=64)
        self._scans: Subscription = transport.subscribe(keys.scan, expected=Scan, maxsize=8)

    async def odom(self) -> Odom:
        """The next odometry increment (EOFError once closed)."""
        while True:
            _key, msg = await self._odoms.recv()
            if isinstance(msg, Odom):
                return msg

    def scans(self) -> list[Scan]:
        """The sweeps queued now."""
        return [m for _k, m in self._scans.take_ready() if isinstance(m, Scan)]

    async def command(self, cmd: CmdVel) -> None:
        """Publish on ``cmd_vel``."""
        await self.transport.publish(self.keys.cmd_vel, cmd)

    async def close(self) -> None:
        """Close both subscriptions."""
        await self._odoms.close()
        await self._scans.close()


async def run_nav_node(transport: Transport, keys: Keys, stack: NavStack,
                       stop: asyncio.Event | None = None, pose_every: int = 2,
                       command_delay: int = COMMAND_LAG_PERIODS, freeze_gc: bool = True,
                       robot: RobotLink | None = None) -> None:
    """Serve navigation on the bus until `stop` is set or the robot link closes.

    Each `Odom` is answered with one `CmdVel` stamped with the odometry's time. `Pose` goes out
    every `pose_every` periods (10 Hz by default), `MoveResult` and `NavResult` as they happen.
    `robot` is where odometry and sweeps come from and commands go (default: `BusRobotLink`
    on `transport`); a sweep is used with the odometry of its own period. `command_delay` is
    how many periods late the robot drives with an answer (the lock-stepped simulator's `lag`,
    the bus protocol's `COMMAND_LAG_PERIODS`, by default; 0 for a robot that drives each
    command as it arrives): the stack then controls on the pose predicted that far ahead
    (`NavStack.set_command_delay`). With `freeze_gc`, every object alive at start is hidden
    from the cyclic garbage collector (`gc.freeze`, after one collection), so its periodic
    full collections do not walk the whole process (the knowledge base, the maps, the
    modules) every few hundred periods.
    """
    stop = stop or asyncio.Event()
    stack.set_command_delay(command_delay)
    if freeze_gc:
        gc.collect()
        gc.freeze()
    link = robot if robot is not None else BusRobotLink(transport, keys)
    goals = transport.subscribe(keys.nav_goal, expected=NavGoal, maxsize=32)
    token = await transport.declare_token(keys.alive("nav"))

    async def take_goals() -> None:
        async for _key, msg in goals:
            if isinstance(msg, NavGoal):
                stack.submit(msg)

    async def serve() -> None:
        n = 0
        while not stop.is_set():
            try:
                odom = await link.odom()
            except EOFError:
                return
            # The robot sends a period's sweep before its odometry and both arrive in order,
            # so when an odometry is served its sweep is already queued: take what is there
            # (no waiting, no yielding) right before. `NavStack.on_odom` pairs the two by
            # stamp, so sweeps taken early wait for their own period.
            for scan in link.scans():
                stack.on_scan(scan)
            out = stack.on_odom(odom)
            await link.command(CmdVel(stamp=odom.stamp, v=out.v, omega=out.omega))
            n += 1
            if n % pose_every == 0:
                await transport.publish(keys.pose, out.pose)
            for m in out.moves:
                await transport.publish(keys.nav_move, m)
            for r in out.results:
                await transport.publish(keys.nav_result, r)

    goal_task = asyncio.create_task(take_goals(), name="nav-goals")
    serve_task = asyncio.create_task(serve(), name="nav-serve")
    stop_task = asyncio.create_task(stop.wait(), name="nav-stop")
    tasks = (goal_task, serve_task, stop_task)
    try:
        await asyncio.wait({serve_task, stop_task}, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for task in tasks:
            task.cancel()
        for task in tasks:
            with contextlib.suppress(asyncio.CancelledError):
                await task
        if robot is None:
            await link.close()
        await goals.close()
        await token.undeclare()

"""The simulator process loop: steps the pybullet world and speaks the bus contract.

Publishes ``sim/scan`` (10 Hz), ``sim/odom`` (every control period, 20 Hz), ``sim/truth`` and
``sim/clock`` (10 Hz) and ``sim/walkers`` (2 Hz); drives with ``cmd_vel`` (see Pipelining);
holds the liveliness token ``alive/sim``. Works over any `bus.protocols.Transport`. Given a
`sim_world.ros2_robot.Ros2Robot`, it is also a ROS 2 robot: each period goes out on ROS 2
topics too, and a ROS 2 Twist drives like a ``cmd_vel``; whichever command was taken last
drives, each only until its own watchdog runs out.

Pacing. With `realtime` the world keeps to the wall clock. Otherwise it steps as fast as it can,
and *lock-steps* with its controller: once some controller has answered an odometry message
(a `CmdVel` stamped with that odometry's time), every period waits for the answer to the
odometry of `lag` periods before and drives with exactly that answer, so a controller that is
slower than the simulation still closes its loop at the simulated rate and a seeded run
replays exactly. A controller that stops answering costs one `answer_timeout` (wall seconds);
then the world free-runs until the next answer arrives.

Pipelining. `lag` (default `bus.messages.COMMAND_LAG_PERIODS` = 2) is an actuation latency of
that many 50 ms periods, as on a real base, kept in every mode (the answer `lag` periods old
drives whenever it has arrived). It is what lets the two processes overlap: while navigation
answers period k, the simulator already steps periods k + 1 and k + 2 with the answers it holds.
With ``lag=0`` they take turns (wall time per period = both CPUs plus two bus hops). Navigation
compensates by controlling on the pose predicted over its commands in flight
(`nav.controller.CommandPredictor`), so tasks end as reliably as without latency.
"""

from __future__ import annotations

import asyncio
import gc
import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from bus.keys import Keys
from bus.messages import COMMAND_LAG_PERIODS, CmdVel
from bus.protocols import Subscription, Transport
from sim_world.world import OfficeWorld

if TYPE_CHECKING:
    from sim_world.ros2_robot import Ros2Robot


@dataclass(frozen=True, slots=True)
class SimNodeSettings:
    """How the simulator process paces itself."""

    realtime: bool = False
    """Keep simulated time to the wall clock instead of stepping as fast as possible."""
    lockstep: bool = True
    """Wait for the controller's answer to each period's odometry (see the module docstring)."""
    lag: int = COMMAND_LAG_PERIODS
    """Periods of actuation latency in lock-step: the answer to the odometry closing period
    ``k`` drives period ``k + lag + 1`` (`bus.messages.COMMAND_LAG_PERIODS`, the default, is
    what the navigation node compensates for; keep the two equal). 0: wait for the answer to
    this period before stepping the next (the two processes take turns, never overlapping);
    ``lag`` > 0: step ``lag`` periods ahead while the controller answers, so a simulator and a
    controller in two processes run in parallel, the controller seeing ``lag`` commands in
    flight (50 ms each) like a real base's latency. Either way the command of each period is
    fixed, so a seeded run replays exactly."""
    answer_timeout: float = 0.5
    """Wall seconds to wait for an answer before free-running."""
    max_sim_time: float | None = None
    """Stop after this many simulated seconds (None: run until stopped)."""
    command_timeout: float = 0.5
    """Simulated seconds after which a command no longer refreshed is replaced by a stop (the
    base's watchdog: a dead controller does not leave the robot driving)."""
    freeze_gc: bool = True
    """At start, collect once and then hide every object alive (modules, the world) from the
    cyclic garbage collector (`gc.freeze`): its periodic full collections otherwise walk all of
    them, several percent of the loop's CPU. Process-wide; objects made later are collected as
    usual."""


@dataclass(slots=True)
class SimStats:
    """What a run of the node did."""

    periods: int = 0
    sim_time: float = 0.0
    wall_time: float = 0.0
    commands: int = 0
    ros2_commands: int = 0
    answer_timeouts: int = 0

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall second."""
        return self.sim_time / self.wall_time if self.wall_time > 0 else 0.0


class _Commands:
    """The drive commands answered so far, read from the ``cmd_vel`` subscription in place.

    The simulator's own loop takes them (polling what has arrived, or waiting for an answer),
    so an answer costs no extra task switch between the transport and the stepping loop.
    """

    def __init__(self, sub: Subscription, now: Callable[[], float]) -> None:
        self.sub = sub
        self.now = now
        self.latest: CmdVel | None = None
        self.taken_at = -math.inf
        """Simulated time the latest command was taken at."""
        self.by_stamp: dict[float, CmdVel] = {}
        self.count = 0
        self.closed = False

    def take(self, msg: CmdVel) -> None:
        self.latest = msg
        self.taken_at = self.now()
        self.by_stamp[msg.stamp] = msg
        if len(self.by_stamp) > 32:  # keep the recent answers only
            for old in sorted(self.by_stamp)[:-16]:
                del self.by_stamp[old]
        self.count += 1

    async def _take_one(self, timeout: float) -> bool:
        """Take one received item (waiting up to `timeout`); False when there is none."""
        if self.closed:
            return False
        try:
            _key, msg = await self.sub.recv(timeout=timeout)
        except TimeoutError:
            return False
        except EOFError:
            self.closed = True
            return False
        if isinstance(msg, CmdVel):
            self.take(msg)
        return True

    def poll(self) -> None:
        """Take every command that has arrived, without waiting (nor yielding to the loop)."""
        for _key, msg in self.sub.take_ready():
            if isinstance(msg, CmdVel):
                self.take(msg)

    async def wait_answer(self, stamp: float, timeout: float) -> bool:
        """Wait until a command stamped at or after `stamp` arrived; False on timeout."""
        self.poll()
        loop = asyncio.get_running_loop()
        deadline = loop.time() + timeout
        while self.latest is None or self.latest.stamp < stamp:
            left = deadline - loop.time()
            if left <= 0 or not await self._take_one(left):
                return False
        return True


async def run_sim_node(transport: Transport, keys: Keys, world: OfficeWorld,
                       settings: SimNodeSettings | None = None,
                       stop: asyncio.Event | None = None,
                       wall_clock: Callable[[], float] = time.monotonic,
                       on_start: Callable[[], None] | None = None,
                       ros: Ros2Robot | None = None) -> SimStats:
    """Run the simulator on the bus until `stop` is set (or `max_sim_time` is reached).

    ``ros``: also be this ROS 2 robot (opened and closed by the caller).
    """
    st = settings or SimNodeSettings()
    if st.lag < 0:
        raise ValueError(f"lag must be at least 0 periods, not {st.lag}")
    stop = stop or asyncio.Event()
    stats = SimStats()
    sub = transport.subscribe(keys.cmd_vel, expected=CmdVel, maxsize=8 + st.lag)
    commands = _Commands(sub, lambda: world.time)
    token = await transport.declare_token(keys.alive("sim"))
    if st.freeze_gc:
        gc.collect()
        gc.freeze()
    answered = False
    seen_at_timeout = 0
    stamps: deque[float] = deque(maxlen=st.lag + 1)
    start_wall, start_sim = wall_clock(), world.time
    if ros is not None:
        ros.begin(world.time)
    if on_start is not None:
        on_start()
    try:
        while not stop.is_set():
            if st.max_sim_time is not None and world.time - start_sim >= st.max_sim_time:
                break
            frame = world.advance()
            stats.periods += 1
            if frame.scan is not None:  # before its odometry: navigation fuses it with that
                await transport.publish(keys.scan, frame.scan)
            await transport.publish(keys.odom, frame.odom)
            if frame.truth is not None:
                await transport.publish(keys.truth, frame.truth)
            if frame.clock is not None:
                await transport.publish(keys.clock, frame.clock)
            if frame.walkers is not None:
                await transport.publish(keys.walkers, frame.walkers)
            if ros is not None:
                ros.publish(frame.odom, frame.scan, frame.scan_ranges)
            stamps.append(frame.odom.stamp)
            wanted = stamps[0] if len(stamps) == stamps.maxlen else None
            if st.lockstep and not st.realtime and (answered or
                                                     commands.count > seen_at_timeout):
                if wanted is not None:
                    answered = await commands.wait_answer(wanted, st.answer_timeout)
                    if not answered:
                        stats.answer_timeouts += 1
                        seen_at_timeout = commands.count
            elif st.realtime:
                ahead = (world.time - start_sim) - (wall_clock() - start_wall)
                await asyncio.sleep(max(0.0, ahead))
                commands.poll()
            else:
                await asyncio.sleep(0)  # let the bus and other tasks run between periods
                commands.poll()
            world.command(*_drive(world.time, commands, wanted, ros, st.command_timeout))
    finally:
        stats.sim_time = world.time - start_sim
        stats.wall_time = wall_clock() - start_wall
        stats.commands = commands.count
        stats.ros2_commands = ros.commands if ros is not None else 0
        await sub.close()
        await token.undeclare()
    return stats


def _drive(now: float, commands: _Commands, wanted: float | None, ros: Ros2Robot | None,
           timeout: float) -> tuple[float, float]:
    """The speeds of the next period: the newest command still within its watchdog, else stop.

    Our own command is the answer to the odometry stamped `wanted` (lock-step), else the
    latest; a ROS 2 Twist taken after it drives instead.
    """
    own = commands.by_stamp.get(wanted) if wanted is not None else None
    own = own or commands.latest
    if own is not None and now - own.stamp > timeout:
        own = None
    if ros is not None:
        ros.take_commands(now)
        theirs = ros.command(now)
        if theirs is not None and (own is None or theirs.stamp >= commands.taken_at):
            return theirs.v, theirs.omega
    return (own.v, own.omega) if own is not None else (0.0, 0.0)

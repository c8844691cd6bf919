"""The simulator process loop: steps the pybullet world and speaks the bus contract.

Publishes ``sim/scan`` (10 Hz), ``sim/odom`` (every control period, 20 Hz), ``sim/truth`` and
``sim/clock`` (10 Hz) and ``sim/walkers`` (2 Hz); applies the latest ``cmd_vel``; holds the
liveliness token ``alive/sim``. Works over any `bus.protocols.Transport`.

Pacing. With `realtime` the world keeps to the wall clock. Otherwise it steps as fast as it can,
and *lock-steps* with its controller: once some controller has answered an odometry message
(a `CmdVel` stamped with that odometry's time), every period waits for the answer to the
odometry of `lag` periods before and drives with exactly that answer, so a controller that is
slower than the simulation still closes its loop at the simulated rate and a seeded run
replays exactly. A controller that stops
answering costs one `answer_timeout` (wall seconds); then the world free-runs until the next
answer arrives. Each period takes about a millisecond of CPU, run between bus I/O on the loop.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from bus.keys import Keys
from bus.messages import CmdVel
from bus.protocols import Transport
from sim_world.world import OfficeWorld


@dataclass(frozen=True, slots=True)
class SimNodeSettings:
    """How the simulator process paces itself."""

    realtime: bool = False
    """Keep simulated time to the wall clock instead of stepping as fast as possible."""
    lockstep: bool = True
    """Wait for the controller's answer to each period's odometry (see the module docstring)."""
    lag: int = 1
    """Periods between an odometry message and the period its answer drives (lock-step only).
    0: wait for the answer to this period before the next; 1 (default): the next period is
    stepped while the controller answers this one, and is driven by the answer to the previous
    one, so a simulator and a controller in two processes run in parallel, with 50 ms of
    control latency like a real base's. Either way the command of each period is fixed, so a
    seeded run replays exactly."""
    answer_timeout: float = 0.5
    """Wall seconds to wait for an answer before free-running."""
    max_sim_time: float | None = None
    """Stop after this many simulated seconds (None: run until stopped)."""
    command_timeout: float = 0.5
    """Simulated seconds after which a command no longer refreshed is replaced by a stop (the
    base's watchdog: a dead controller does not leave the robot driving)."""


@dataclass(slots=True)
class SimStats:
    """What a run of the node did."""

    periods: int = 0
    sim_time: float = 0.0
    wall_time: float = 0.0
    commands: int = 0
    answer_timeouts: int = 0

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall second."""
        return self.sim_time / self.wall_time if self.wall_time > 0 else 0.0


class _Commands:
    """The latest drive command, filled by a task reading ``cmd_vel``."""

    def __init__(self) -> None:
        self.latest: CmdVel | None = None
        self.by_stamp: dict[float, CmdVel] = {}
        self.count = 0
        self.event = asyncio.Event()

    def take(self, msg: CmdVel) -> None:
        self.latest = msg
        self.by_stamp[msg.stamp] = msg
        if len(self.by_stamp) > 32:  # keep the recent answers only
            for old in sorted(self.by_stamp)[:-16]:
                del self.by_stamp[old]
        self.count += 1
        self.event.set()

    async def wait_answer(self, stamp: float, timeout: float) -> bool:
        """Wait until a command stamped at or after `stamp` arrived; False on timeout."""
        loop = asyncio.get_running_loop()
        deadline = loop.time() + timeout
        while self.latest is None or self.latest.stamp < stamp:
            self.event.clear()
            left = deadline - loop.time()
            if left <= 0:
                return False
            try:
                await asyncio.wait_for(self.event.wait(), left)
            except TimeoutError:
                return False
        return True


async def run_sim_node(transport: Transport, keys: Keys, world: OfficeWorld,
                       settings: SimNodeSettings | None = None,
                       stop: asyncio.Event | None = None,
                       wall_clock: Callable[[], float] = time.monotonic,
                       on_start: Callable[[], None] | None = None) -> SimStats:
    """Run the simulator on the bus until `stop` is set (or `max_sim_time` is reached)."""
    st = settings or SimNodeSettings()
    stop = stop or asyncio.Event()
    stats = SimStats()
    commands = _Commands()
    sub = transport.subscribe(keys.cmd_vel, expected=CmdVel, maxsize=8)
    token = await transport.declare_token(keys.alive("sim"))

    async def read_commands() -> None:
        async for _key, msg in sub:
            if isinstance(msg, CmdVel):
                commands.take(msg)

    reader = asyncio.create_task(read_commands(), name="sim-cmd-vel")
    answered = False
    seen_at_timeout = 0
    stamps: deque[float] = deque(maxlen=st.lag + 1)
    start_wall, start_sim = wall_clock(), world.time
    if on_start is not None:
        on_start()
    try:
        while not stop.is_set():
            if st.max_sim_time is not None and world.time - start_sim >= st.max_sim_time:
                break
            frame = world.advance()
            stats.periods += 1
            if frame.scan is not None:
                await transport.publish(keys.scan, frame.scan)
            await transport.publish(keys.odom, frame.odom)
            if frame.truth is not None:
                await transport.publish(keys.truth, frame.truth)
            if frame.clock is not None:
                await transport.publish(keys.clock, frame.clock)
            if frame.walkers is not None:
                await transport.publish(keys.walkers, frame.walkers)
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
            else:
                await asyncio.sleep(0)  # let the bus and other tasks run between periods
            latest = commands.by_stamp.get(wanted) if wanted is not None else None
            latest = latest or commands.latest
            if latest is not None and world.time - latest.stamp <= st.command_timeout:
                world.command(latest.v, latest.omega)
            else:
                world.command(0.0, 0.0)
    finally:
        stats.sim_time = world.time - start_sim
        stats.wall_time = wall_clock() - start_wall
        stats.commands = commands.count
        reader.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await reader
        await sub.close()
        await token.undeclare()
    return stats

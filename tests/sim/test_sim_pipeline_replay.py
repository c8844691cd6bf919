"""The pipelined loop (simulator `lag` periods ahead, navigation predicting over the commands in
flight) replays exactly from a seed over the in-memory bus, and still reaches its goal."""

from __future__ import annotations

import asyncio
from typing import TypeVar

import numpy as np
import pytest

from bus.keys import Keys
from bus.memory import MemoryHub, MemoryTransport
from bus.messages import COMMAND_LAG_PERIODS, CmdVel, NavGoal, NavResult, NavStatus, Truth
from bus.protocols import Subscription
from nav.navigator import NavStack
from nav.node import run_nav_node
from sim_world.office_map import load_map
from sim_world.sim_node import SimNodeSettings, run_sim_node
from sim_world.world import OfficeWorld

pytestmark = pytest.mark.sim

KEYS = Keys("replay")
T = TypeVar("T")


async def _drive(seed: int) -> tuple[list[tuple[float, float, float]], list[Truth], NavResult]:
    office = load_map()
    regions = {n: office.region(n).anchor for n in ["shop", *office.rooms]}
    hub = MemoryHub()
    stop = asyncio.Event()
    with OfficeWorld(office, np.random.default_rng(seed)) as world:
        async with MemoryTransport(hub) as sim_bus, MemoryTransport(hub) as nav_bus, \
                MemoryTransport(hub) as user:
            cmds = user.subscribe(KEYS.cmd_vel, expected=CmdVel, maxsize=100_000)
            truths = user.subscribe(KEYS.truth, expected=Truth, maxsize=100_000)
            results = user.subscribe(KEYS.nav_result, expected=NavResult)
            stack = NavStack(office.free, office.cell_size, office.shop.anchor, regions)
            taken = _tell_when_submitted(stack)
            nav = asyncio.create_task(run_nav_node(nav_bus, KEYS, stack, stop))
            assert await user.wait_for_subscribers(KEYS.nav_goal, 5.0)
            # The stack holds the goal before the simulator starts, so the run does not depend
            # on when the event loop gets round to it.
            await user.publish(KEYS.nav_goal, NavGoal(stamp=0.0, task_id="r", goal="room1"))
            await asyncio.wait_for(taken.wait(), 5.0)
            sim = asyncio.create_task(run_sim_node(
                sim_bus, KEYS, world, SimNodeSettings(max_sim_time=60.0), stop))
            try:
                _, res = await results.recv(timeout=60.0)
            finally:
                stop.set()
                await asyncio.wait_for(asyncio.gather(nav, sim), 10.0)
            got = [(c.stamp, c.v, c.omega) for c in await _queued(cmds, CmdVel)]
            seen = await _queued(truths, Truth)
    assert isinstance(res, NavResult)
    return got, seen, res


def _tell_when_submitted(stack: NavStack) -> asyncio.Event:
    """An event set once the nav node has handed the stack a goal."""
    taken = asyncio.Event()
    submit = stack.submit

    def submit_and_tell(goal: NavGoal) -> None:
        submit(goal)
        taken.set()

    stack.submit = submit_and_tell  # type: ignore[method-assign]
    return taken


async def _queued(sub: Subscription, kind: type[T]) -> list[T]:
    out: list[T] = []
    for _, msg in sub.take_ready():
        assert isinstance(msg, kind)
        out.append(msg)
    return out


def test_pipelined_loop_replays_exactly_and_reaches_the_goal() -> None:
    assert SimNodeSettings().lag == COMMAND_LAG_PERIODS > 0
    first = asyncio.run(asyncio.wait_for(_drive(3), 120.0))
    again = asyncio.run(asyncio.wait_for(_drive(3), 120.0))
    assert first[2].status is NavStatus.SUCCEEDED
    assert len(first[0]) > 100
    assert first == again

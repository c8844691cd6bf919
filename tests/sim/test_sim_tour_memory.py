"""The robot drives from the shop to every room over the in-memory bus: sim node + nav node."""

from __future__ import annotations

import asyncio
import math

import numpy as np
import pytest

from bus.keys import Keys
from bus.memory import MemoryHub, MemoryTransport
from bus.messages import NavGoal, NavResult, NavStatus, Pose, Truth
from nav.navigator import NavStack
from nav.node import run_nav_node
from sim_world.office_map import load_map
from sim_world.sim_node import SimNodeSettings, run_sim_node
from sim_world.world import OfficeWorld

pytestmark = pytest.mark.sim

KEYS = Keys("tour")


async def _tour(goals: list[str]) -> tuple[list[NavResult], list[float], list[float]]:
    office = load_map()
    regions = {n: office.region(n).anchor for n in ["shop", *office.rooms]}
    hub = MemoryHub()
    stop = asyncio.Event()
    with OfficeWorld(office, np.random.default_rng(7)) as world:
        async with MemoryTransport(hub) as sim_bus, MemoryTransport(hub) as nav_bus, \
                MemoryTransport(hub) as user:
            results_sub = user.subscribe(KEYS.nav_result, expected=NavResult)
            truth_sub = user.subscribe(KEYS.truth, expected=Truth, maxsize=100_000)
            pose_sub = user.subscribe(KEYS.pose, expected=Pose, maxsize=100_000)
            truths: dict[float, Truth] = {}
            poses: list[Pose] = []

            async def collect() -> None:
                async for _, t in truth_sub:
                    assert isinstance(t, Truth)
                    truths[t.stamp] = t

            async def collect_poses() -> None:
                async for _, p in pose_sub:
                    assert isinstance(p, Pose)
                    poses.append(p)

            collectors = [asyncio.create_task(collect()), asyncio.create_task(collect_poses())]
            stack = NavStack(office.free, office.cell_size, office.shop.anchor, regions)
            nav = asyncio.create_task(run_nav_node(nav_bus, KEYS, stack, stop))
            sim = asyncio.create_task(run_sim_node(
                sim_bus, KEYS, world, SimNodeSettings(max_sim_time=900.0), stop))
            results = []
            try:
                assert await user.wait_for_subscribers(KEYS.nav_goal, 5.0)
                for i, goal in enumerate(goals):
                    await user.publish(KEYS.nav_goal, NavGoal(stamp=0.0, task_id=f"t{i}",
                                                              goal=goal, max_steps=120))
                    _, res = await results_sub.recv(timeout=60.0)
                    assert isinstance(res, NavResult)
                    results.append(res)
                    assert world.truth_cell() == office.region(goal).anchor
            finally:
                stop.set()
                await asyncio.wait_for(asyncio.gather(nav, sim), 10.0)
                for task in collectors:
                    task.cancel()
                await asyncio.gather(*collectors, return_exceptions=True)
            pos_err, head_err = [], []
            for p in poses:
                t = truths.get(p.stamp)
                if t is not None:
                    pos_err.append(math.hypot(p.x - t.x, p.y - t.y))
                    d = p.theta - t.theta
                    head_err.append(abs(math.atan2(math.sin(d), math.cos(d))))
    return results, pos_err, head_err


def test_shop_to_every_room_over_memory_bus() -> None:
    # One tour from the shop through every room and back (the round trips shop -> room -> shop
    # for each room run over real zenoh in test_sim_tour_zenoh.py, marked slow).
    goals = ["room4", "room5", "room3", "room2", "room1", "shop"]
    results, pos_err, head_err = asyncio.run(asyncio.wait_for(_tour(goals), 120.0))
    assert [r.status for r in results] == [NavStatus.SUCCEEDED] * len(goals)
    assert all(r.success for r in results)
    assert len(pos_err) > 100
    assert math.sqrt(np.mean(np.square(pos_err))) < 0.05
    assert math.degrees(math.sqrt(np.mean(np.square(head_err)))) < 2.0

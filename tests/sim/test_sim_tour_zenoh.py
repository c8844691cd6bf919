"""Over a real zenoh session on loopback: the simulator in its own process (`krr-assistant sim`),
navigation here; the robot drives from the shop to every room (and back)."""

from __future__ import annotations

import asyncio
import os
import subprocess
import sys
from pathlib import Path

import pytest

from bus.config import ZenohConfig
from bus.keys import Keys
from bus.messages import NavGoal, NavResult, NavStatus, Truth
from bus.zenoh_transport import ZenohTransport
from nav.navigator import NavStack
from nav.node import run_nav_node
from sim_world.office_map import load_map
from tests.fixtures.net import free_port

pytestmark = pytest.mark.sim

ROOT = Path(__file__).resolve().parents[2]


async def _tour(goals: list[str], robot: str) -> list[tuple[NavResult, tuple[int, int]]]:
    office = load_map()
    keys = Keys(robot)
    port = free_port()
    regions = {n: office.region(n).anchor for n in ["shop", *office.rooms]}
    stop = asyncio.Event()
    async with await ZenohTransport.open(ZenohConfig.loopback(port)) as bus:
        results = bus.subscribe(keys.nav_result, expected=NavResult)
        truths = bus.subscribe(keys.truth, expected=Truth, maxsize=4)
        alive = bus.watch_liveliness(keys.alive("sim"))
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        proc = subprocess.Popen(
            [sys.executable, "-m", "assistant.cli", "sim", "--robot", robot, "--connect",
             f"tcp/127.0.0.1:{port}", "--seed", "5"],
            cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        stack = NavStack(office.free, office.cell_size, office.shop.anchor, regions)
        nav = asyncio.create_task(run_nav_node(bus, keys, stack, stop))
        out = []
        try:
            event = await alive.recv(timeout=60.0)
            assert event.alive
            assert await bus.wait_for_subscribers(keys.cmd_vel, 20.0)
            assert await bus.wait_for_subscribers(keys.nav_goal, 20.0)
            for i, goal in enumerate(goals):
                await bus.publish(keys.nav_goal, NavGoal(stamp=0.0, task_id=f"z{i}", goal=goal,
                                                         max_steps=150))
                _, res = await results.recv(timeout=120.0)
                assert isinstance(res, NavResult)
                _, truth = await truths.recv(timeout=10.0)
                assert isinstance(truth, Truth)
                out.append((res, office.cell_at(truth.x, truth.y)))
        finally:
            stop.set()
            await asyncio.wait_for(nav, 10.0)
            proc.terminate()
            proc.wait(15)
        assert proc.returncode == 0, proc.stderr.read() if proc.stderr else ""
    return out


@pytest.mark.slow
def test_shop_to_every_room_and_back_over_zenoh() -> None:
    office = load_map()
    goals: list[str] = []
    for room in office.rooms:
        goals += [room, "shop"]
    got = asyncio.run(asyncio.wait_for(_tour(goals, "zenohtour"), 900.0))
    assert [r.status for r, _ in got] == [NavStatus.SUCCEEDED] * len(goals)
    for goal, (res, truth_cell) in zip(goals, got, strict=True):
        assert res.cell == office.region(goal).anchor
        assert truth_cell == office.region(goal).anchor  # the truth agrees with the EKF


def test_shop_to_a_room_over_zenoh() -> None:
    got = asyncio.run(asyncio.wait_for(_tour(["room4"], "zenohshort"), 300.0))
    (res, truth_cell), = got
    assert res.status is NavStatus.SUCCEEDED
    assert truth_cell == load_map().region("room4").anchor

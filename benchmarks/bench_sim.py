"""Speed of the whole simulated loop: pybullet physics (240 Hz), lidar (10 Hz), walkers, EKF,
executor, navigator and every bus message, headless, against the issue's target of 30x real time.

The simulator node and the navigation node run as they do in production (sim_world.sim_node,
nav.navigator.run_nav_node), joined by a bus, driving a tour shop -> each room -> shop with
walkers active. Figures: simulated seconds per wall second (the real-time factor) and per CPU
second of this process (what the loop costs, independent of other load on the machine).

    .venv/bin/python benchmarks/bench_sim.py [--sim-seconds 300] [--bus memory|zenoh] [--json]

``--bus memory`` (default) joins the two nodes in one process with MemoryTransport (the codec runs
on every message as on the wire); ``--bus zenoh`` runs the simulator in a child process
(`krr-assistant sim`) and navigation here, over zenoh on loopback (the real-time factor then
counts both processes' lock-stepped round trips; CPU is this process's only).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from bus.config import ZenohConfig
from bus.keys import Keys
from bus.memory import MemoryHub, MemoryTransport
from bus.messages import Clock, NavGoal, NavResult
from bus.protocols import Transport
from nav.navigator import NavStack, run_nav_node
from sim_world.office_map import OfficeMap, load_map
from sim_world.sim_node import SimNodeSettings, run_sim_node
from sim_world.world import OfficeWorld

ROOT = Path(__file__).resolve().parents[1]
TARGET = 30.0


def _stack(office: OfficeMap) -> NavStack:
    regions = {n: office.region(n).anchor for n in ["shop", *office.rooms]}
    return NavStack(office.free, office.cell_size, office.shop.anchor, regions)


async def _tour(bus: Transport, keys: Keys, office: OfficeMap, stop: asyncio.Event,
                done: list[NavResult]) -> None:
    results = bus.subscribe(keys.nav_result, expected=NavResult)
    await bus.wait_for_subscribers(keys.nav_goal, 10.0)
    n = 0
    while not stop.is_set():
        for room in office.rooms:
            for goal in (room, "shop"):
                n += 1
                await bus.publish(keys.nav_goal, NavGoal(stamp=0.0, task_id=f"b{n}", goal=goal))
                async for _key, msg in results:
                    if isinstance(msg, NavResult) and msg.task_id == f"b{n}":
                        done.append(msg)
                        break


async def bench_memory(sim_seconds: float, seed: int) -> dict[str, float]:
    office = load_map()
    keys = Keys("bench")
    hub = MemoryHub()
    stop = asyncio.Event()
    done: list[NavResult] = []
    with OfficeWorld(office, np.random.default_rng(seed)) as world:
        async with MemoryTransport(hub) as sim_bus, MemoryTransport(hub) as nav_bus:
            nav = asyncio.create_task(run_nav_node(nav_bus, keys, _stack(office), stop))
            tour = asyncio.create_task(_tour(nav_bus, keys, office, stop, done))
            cpu0 = time.process_time()
            stats = await run_sim_node(sim_bus, keys, world, SimNodeSettings(
                max_sim_time=sim_seconds), stop)
            cpu = time.process_time() - cpu0
            stop.set()
            for task in (nav, tour):
                task.cancel()
            await asyncio.gather(nav, tour, return_exceptions=True)
    return {"sim_s": stats.sim_time, "wall_s": stats.wall_time, "cpu_s": cpu,
            "rtf_wall": stats.real_time_factor, "rtf_cpu": stats.sim_time / cpu,
            "periods": stats.periods, "tasks_done": len(done),
            "tasks_succeeded": sum(r.success for r in done),
            "answer_timeouts": stats.answer_timeouts}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


async def bench_zenoh(sim_seconds: float, seed: int) -> dict[str, float]:
    from bus.zenoh_transport import ZenohTransport

    office = load_map()
    keys = Keys("bench")
    port = _free_port()
    stop = asyncio.Event()
    done: list[NavResult] = []
    async with await ZenohTransport.open(ZenohConfig.loopback(port)) as bus:
        clock = bus.subscribe(keys.clock, expected=Clock, maxsize=4)
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        proc = subprocess.Popen(
            [sys.executable, "-m", "assistant.cli", "sim", "--robot", keys.robot, "--connect",
             f"tcp/127.0.0.1:{port}", "--sim-time", str(sim_seconds), "--seed", str(seed)],
            cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        try:
            nav = asyncio.create_task(run_nav_node(bus, keys, _stack(office), stop))
            tour = asyncio.create_task(_tour(bus, keys, office, stop, done))
            _, first = await clock.recv(timeout=30.0)
            t_wall, cpu0 = time.perf_counter(), time.process_time()
            assert isinstance(first, Clock)
            last = first
            while proc.poll() is None:
                try:
                    _, msg = await clock.recv(timeout=2.0)
                except TimeoutError:
                    continue
                if isinstance(msg, Clock):
                    last = msg
            wall = time.perf_counter() - t_wall
            cpu = time.process_time() - cpu0
        finally:
            stop.set()
            if proc.poll() is None:
                proc.terminate()
            proc.wait(10)
        for task in (nav, tour):
            task.cancel()
        await asyncio.gather(nav, tour, return_exceptions=True)
    sim = last.stamp - first.stamp
    return {"sim_s": sim, "wall_s": wall, "cpu_s_nav_process": cpu, "rtf_wall": sim / wall,
            "tasks_done": len(done), "tasks_succeeded": sum(r.success for r in done)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sim-seconds", type=float, default=300.0)
    ap.add_argument("--bus", choices=("memory", "zenoh"), default="memory")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    runner = bench_memory if args.bus == "memory" else bench_zenoh
    res = asyncio.run(runner(args.sim_seconds, args.seed))
    res = {"bus": args.bus, "target_rtf": TARGET, **res}
    if args.json:
        print(json.dumps(res))
        return
    print(f"whole loop over the {args.bus} bus: {res['sim_s']:.0f} simulated s in "
          f"{res['wall_s']:.1f} wall s")
    print(f"  real-time factor (wall): x{res['rtf_wall']:.1f}  (target x{TARGET:.0f}: "
          f"{'met' if res['rtf_wall'] >= TARGET else 'NOT met'})")
    if "rtf_cpu" in res:
        print(f"  real-time factor per CPU second of the process: x{res['rtf_cpu']:.1f}")
    print(f"  navigation tasks finished: {res['tasks_done']} "
          f"({res['tasks_succeeded']} succeeded)")
    print(f"  machine load average (1 min): {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()

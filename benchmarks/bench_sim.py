"""Speed of the whole simulated loop: pybullet physics (240 Hz), lidar (10 Hz), walkers, EKF,
executor, navigator and every bus message, headless, against the issue's target of 30x real time.

The simulator node and the navigation node run as they do in production (sim_world.sim_node,
nav.node.run_nav_node), joined by a bus, driving a tour shop -> each room -> shop with
walkers active. Figures: simulated seconds per wall second (the real-time factor) and per CPU
second of this process (what the loop costs, independent of other load on the machine).

    .venv/bin/python benchmarks/bench_sim.py [--sim-seconds 300] [--bus KIND] [--json]
        [--lag N] [--no-compensation]

KIND: ``memory`` (default) joins the two nodes in one process with MemoryTransport (the codec
runs on every message as on the wire); ``zenoh`` runs the simulator in a child process
(`krr-assistant sim`, the production path) and navigation here, over zenoh on loopback: the
simulator steps `bus.messages.COMMAND_LAG_PERIODS` periods ahead of navigation, so the two
processes overlap, and the figures are timed on the odometry navigation serves (nothing extra
is subscribed); CPU is given per process (the child's from /proc). ``none`` and ``world``
measure the parts: the same loop with no bus at all (no latency), and the world alone
(physics, lidar, walkers; no navigation). ``--lag`` sets the simulator's lag on the memory bus
(the zenoh child always runs the default); ``--no-compensation`` makes navigation ignore the
commands in flight (with lag 2 its tasks then never finish: every move oscillates and is
reported blocked).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from _loopback import free_port

from bus.config import ZenohConfig
from bus.keys import Keys
from bus.memory import MemoryHub, MemoryTransport
from bus.messages import COMMAND_LAG_PERIODS, NavGoal, NavResult, Odom
from bus.protocols import Transport
from nav.navigator import NavStack, StackOutput
from nav.node import run_nav_node
from sim_world.map_model import SHOP
from sim_world.office_map import OfficeMap, load_map
from sim_world.sim_node import SimNodeSettings, run_sim_node
from sim_world.world import OfficeWorld

ROOT = Path(__file__).resolve().parents[1]
TARGET = 30.0


def _stack(office: OfficeMap) -> NavStack:
    return NavStack(office.free, office.cell_size, office.shop.anchor, office.anchors())


async def _tour(bus: Transport, keys: Keys, office: OfficeMap, stop: asyncio.Event,
                done: list[NavResult]) -> None:
    results = bus.subscribe(keys.nav_result, expected=NavResult)
    await bus.wait_for_subscribers(keys.nav_goal, 10.0)
    n = 0
    while not stop.is_set():
        for room in office.rooms:
            for goal in (room, SHOP):
                n += 1
                await bus.publish(keys.nav_goal, NavGoal(stamp=0.0, task_id=f"b{n}", goal=goal))
                async for _key, msg in results:
                    if isinstance(msg, NavResult) and msg.task_id == f"b{n}":
                        done.append(msg)
                        break


async def bench_memory(sim_seconds: float, seed: int, lag: int = COMMAND_LAG_PERIODS,
                       compensate: bool = True, map_path: str | None = None
                       ) -> dict[str, float]:
    office = load_map(map_path)
    keys = Keys("bench")
    hub = MemoryHub()
    stop = asyncio.Event()
    done: list[NavResult] = []
    with OfficeWorld(office, np.random.default_rng(seed)) as world:
        async with MemoryTransport(hub) as sim_bus, MemoryTransport(hub) as nav_bus:
            nav = asyncio.create_task(run_nav_node(nav_bus, keys, _stack(office), stop,
                                                   command_delay=lag if compensate else 0))
            tour = asyncio.create_task(_tour(nav_bus, keys, office, stop, done))
            cpu0 = time.process_time()
            stats = await run_sim_node(sim_bus, keys, world, SimNodeSettings(
                max_sim_time=sim_seconds, lag=lag), stop)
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


def bench_inprocess(sim_seconds: float, seed: int, with_nav: bool = True,
                    map_path: str | None = None) -> dict[str, float]:
    """The same loop without a bus (world + navigation called directly), or the world alone."""
    office = load_map(map_path)
    goals = [g for room in office.rooms for g in (room, SHOP)]
    done = ok = 0
    with OfficeWorld(office, np.random.default_rng(seed)) as world:
        stack = _stack(office)
        stack.submit(NavGoal(stamp=0.0, task_id="b0", goal=goals[0]))
        periods = int(sim_seconds * world.settings.control_hz)
        wall0, cpu0 = time.perf_counter(), time.process_time()
        for _ in range(periods):
            frame = world.advance()
            if not with_nav:
                continue
            if frame.scan is not None:
                stack.on_scan(frame.scan)
            out = stack.on_odom(frame.odom)
            world.command(out.v, out.omega)
            for res in out.results:
                done += 1
                ok += int(res.success)
                stack.submit(NavGoal(stamp=0.0, task_id=f"b{done}", goal=goals[done % len(goals)]))
        wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
        sim = world.time
    return {"sim_s": sim, "wall_s": wall, "cpu_s": cpu, "rtf_wall": sim / wall,
            "rtf_cpu": sim / cpu, "periods": periods, "tasks_done": done, "tasks_succeeded": ok}


def _proc_cpu(pid: int) -> float:
    """CPU seconds (user + system) a running process has used so far (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


_Mark = tuple[float, float, float, float, float]
"""Simulated time, wall time, this process's CPU, the simulator's, the attached processes'."""


class _Probe(NavStack):
    """The navigation stack, timing the odometry it serves (so the bench subscribes nothing
    the production runtime does not: no extra ``sim/clock`` traffic crosses the processes)."""

    child_pid = 0
    attached_pids: tuple[int, ...] = ()

    def __init__(self, office: OfficeMap) -> None:
        super().__init__(office.free, office.cell_size, office.shop.anchor, office.anchors())
        self.first: _Mark | None = None
        self.last: _Mark = (0.0, 0.0, 0.0, 0.0, 0.0)
        self.n = 0

    def on_odom(self, odom: Odom) -> StackOutput:
        if self.first is None or self.n % 100 == 0:
            mark = (odom.stamp, time.perf_counter(), time.process_time(),
                    self._cpu((self.child_pid,), 3), self._cpu(self.attached_pids, 4))
            if self.first is None:
                self.first = mark
            self.last = mark
        self.n += 1
        return super().on_odom(odom)

    def _cpu(self, pids: tuple[int, ...], field: int) -> float:
        with contextlib.suppress(OSError, IndexError, ValueError):
            return sum(_proc_cpu(pid) for pid in pids)
        return self.last[field]


async def bench_zenoh(sim_seconds: float, seed: int, compensate: bool = True,
                      attach: tuple[tuple[str, ...], ...] = (),
                      attach_root: Path = ROOT) -> dict[str, float]:
    """The loop over zenoh; ``attach``: further `krr-assistant` commands (e.g. a monitor)
    joined to the same bus before the simulator starts, each told ``--connect`` the hub and
    awaited until it prints its first stdout line (its ready line); they run from the source
    tree ``attach_root`` (another commit's, to compare versions side by side)."""
    from bus.zenoh_transport import ZenohTransport

    office = load_map()
    keys = Keys("bench")
    port = free_port()
    stop = asyncio.Event()
    done: list[NavResult] = []
    stack = _Probe(office)
    async with await ZenohTransport.open(ZenohConfig.loopback(port)) as bus:
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        attached = [subprocess.Popen(
            [sys.executable, "-m", "assistant.cli", *argv, "--connect", f"tcp/127.0.0.1:{port}"],
            cwd=attach_root, env=dict(os.environ, PYTHONPATH=str(attach_root)),
            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
            for argv in attach]
        for other in attached:
            assert other.stdout is not None
            await asyncio.to_thread(other.stdout.readline)
        stack.attached_pids = tuple(other.pid for other in attached)
        proc = subprocess.Popen(
            [sys.executable, "-m", "assistant.cli", "sim", "--robot", keys.robot, "--connect",
             f"tcp/127.0.0.1:{port}", "--sim-time", str(sim_seconds), "--seed", str(seed)],
            cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        stack.child_pid = proc.pid
        try:
            nav = asyncio.create_task(run_nav_node(
                bus, keys, stack, stop,
                command_delay=COMMAND_LAG_PERIODS if compensate else 0))
            tour = asyncio.create_task(_tour(bus, keys, office, stop, done))
            while proc.poll() is None:  # a benchmark, not a test: polling the child is fine
                await asyncio.sleep(0.1)
        finally:
            stop.set()
            if proc.poll() is None:
                proc.terminate()
            proc.wait(10)
            attached_cpu = sum(_proc_cpu(other.pid) for other in attached)
            for other in attached:
                other.terminate()
                other.wait(30)

        for task in (nav, tour):
            task.cancel()
        await asyncio.gather(nav, tour, return_exceptions=True)
    if stack.first is None:
        raise RuntimeError("the simulator never published odometry")
    (s0, w0, c0, k0, a0), (s1, w1, c1, k1, a1) = stack.first, stack.last
    sim, wall, cpu, cpu_sim = s1 - s0, w1 - w0, c1 - c0, k1 - k0
    return {"sim_s": sim, "wall_s": wall, "cpu_s_nav_process": cpu, "cpu_s_sim_process": cpu_sim,
            "rtf_wall": sim / wall, "rtf_cpu_busiest_process": sim / max(cpu, cpu_sim),
            "rtf_cpu_both_processes": sim / (cpu + cpu_sim),
            "tasks_done": len(done), "tasks_succeeded": sum(r.success for r in done),
            **({"cpu_s_attached": attached_cpu, "cpu_s_attached_timed": a1 - a0}
               if attach else {})}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sim-seconds", type=float, default=300.0)
    ap.add_argument("--bus", choices=("memory", "zenoh", "none", "world"), default="memory",
                    help="memory (default), zenoh (sim in a child process), none (world and "
                         "navigation called directly), world (physics and sensors alone)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--lag", type=int, default=COMMAND_LAG_PERIODS,
                    help="memory bus only: the simulator's lock-step lag in periods (default: "
                         "bus.messages.COMMAND_LAG_PERIODS, which the zenoh child always uses)")
    ap.add_argument("--no-compensation", action="store_true",
                    help="navigation controls on the measured pose, ignoring the commands in "
                         "flight (to see what the latency costs without prediction)")
    ap.add_argument("--map", metavar="FILE", default=None,
                    help="map file for --bus memory, none or world (default: the embedded "
                         "office), e.g. sim_world/maps/building.toml")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    if args.map is not None and args.bus == "zenoh":
        ap.error("--map works with --bus memory, none or world")
    if args.bus in ("none", "world"):
        res = bench_inprocess(args.sim_seconds, args.seed, with_nav=args.bus == "none",
                              map_path=args.map)
    elif args.bus == "memory":
        res = asyncio.run(bench_memory(args.sim_seconds, args.seed, args.lag,
                                       not args.no_compensation, args.map))
    else:
        res = asyncio.run(bench_zenoh(args.sim_seconds, args.seed, not args.no_compensation))
    res = {"bus": args.bus, "target_rtf": TARGET, **res}
    if args.json:
        print(json.dumps(res))
        return
    what = {"none": "world + navigation without a bus", "world": "world alone (no navigation)"
            }.get(args.bus, f"whole loop over the {args.bus} bus")
    print(f"{what}: {res['sim_s']:.0f} simulated s in {res['wall_s']:.1f} wall s")
    print(f"  real-time factor (wall): x{res['rtf_wall']:.1f}  (target x{TARGET:.0f}: "
          f"{'met' if res['rtf_wall'] >= TARGET else 'NOT met'})")
    if "rtf_cpu" in res:
        print(f"  real-time factor per CPU second of the process: x{res['rtf_cpu']:.1f}")
    if "rtf_cpu_busiest_process" in res:
        print(f"  per CPU second: x{res['rtf_cpu_busiest_process']:.1f} for the busier process "
              f"(sim {res['cpu_s_sim_process']:.1f} s, nav {res['cpu_s_nav_process']:.1f} s CPU), "
              f"x{res['rtf_cpu_both_processes']:.1f} for both together")
    print(f"  navigation tasks finished: {res['tasks_done']} "
          f"({res['tasks_succeeded']} succeeded)")
    print(f"  machine load average (1 min): {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()

"""What being a ROS 2 robot costs the simulator: the adapter per message, and the real-time factor.

Two parts, in one process:

* The adapter's cost per message, in microseconds: a sweep (`bus.messages.Scan`, the world's
  lidar) encoded as sensor_msgs/LaserScan and published, an odometry increment integrated,
  encoded as nav_msgs/Odometry and published, each as `sim_world.ros2_robot.Ros2Robot` does it;
  and the decoding of each (what a subscriber pays). A subscriber in another process is
  joined, so every publish really leaves the process; the publishes are paced (bursts of
  ten) so that it keeps up, as at sensor rates, and a full link never blocks the sender.
* The simulator's real-time factor with and without ``--ros2``: `sim_world.sim_node.run_sim_node`
  free-running over zenoh on loopback (no controller, no subscriber: the simulator's own cost),
  the same world and seed for the same simulated seconds, the two modes interleaved
  ``--repeats`` times; the best of each is compared and the ratio printed (the issue wants at
  least 0.9). ``--subscriber`` adds a subscriber to every key, ours and ROS 2's, in another
  process, so every sample of either mode is sent.

    .venv/bin/python -m benchmarks.bench_ros2 [--sim-seconds 60] [--repeats 3] [--subscriber]
        [--json]
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks._loopback import free_port
from bus.config import ZenohConfig
from bus.keys import Keys
from bus.messages import Odom, Scan
from bus.ros2 import convert
from bus.ros2.cdr import interfaces
from bus.zenoh_transport import ZenohTransport
from sim_world.office_map import load_map
from sim_world.ros2_robot import Ros2Robot, Ros2RobotSettings
from sim_world.sim_node import SimNodeSettings, run_sim_node
from sim_world.world import OfficeWorld

ROOT = Path(__file__).resolve().parents[1]
TARGET_RATIO = 0.9


def _per_call_us(fn: Callable[[], object], n: int) -> float:
    """Median of five timed batches of ``n`` calls, microseconds per call."""
    fn()
    batches = []
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        batches.append((time.perf_counter() - t0) / n * 1e6)
    return statistics.median(batches)


async def _paced_us(fn: Callable[[], object], n: int, burst: int = 10,
                    pause: float = 0.005) -> float:
    """Microseconds per call of ``n`` calls made ``burst`` at a time, ``pause`` s apart.

    Paced, so that the subscriber keeps up and the publisher never waits on a full link
    (what a sender at sensor rates sees); only the calls themselves are timed.
    """
    fn()
    spent = 0.0
    for i in range(0, n, burst):
        t0 = time.perf_counter()
        for _ in range(min(burst, n - i)):
            fn()
        spent += time.perf_counter() - t0
        await asyncio.sleep(pause)
    return spent / n * 1e6


def _frames(seed: int) -> tuple[Scan, Odom]:
    """A real sweep and odometry increment of the office world."""
    with OfficeWorld(load_map(), np.random.default_rng(seed)) as world:
        world.command(0.3, 0.2)
        scan = None
        while scan is None:
            frame = world.advance()
            scan = frame.scan
        return scan, frame.odom


_LISTENER = """
import asyncio, sys
from bus.config import ZenohConfig
from bus.zenoh_transport import ZenohTransport

async def main():
    async with await ZenohTransport.open(ZenohConfig.loopback(int(sys.argv[1]))) as bus:
        stream = bus.subscribe_wire(sys.argv[2], maxsize=1024)
        print("ready", flush=True)
        reader = asyncio.create_task(asyncio.to_thread(sys.stdin.read))
        while not reader.done():
            for _ in stream.take_ready():
                pass
            await asyncio.sleep(0.01)

asyncio.run(main())
"""
"""A subscriber to ``argv[2]`` in its own process (receiving costs it, not the publisher)."""


class _Listener:
    """`_LISTENER` running beside the benchmark until the block ends."""

    def __init__(self, port: int, key_expr: str) -> None:
        self.proc = subprocess.Popen([sys.executable, "-c", _LISTENER, str(port), key_expr],
                                     cwd=ROOT, env=dict(os.environ, PYTHONPATH=str(ROOT)),
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)

    async def __aenter__(self) -> _Listener:
        assert self.proc.stdout is not None
        await asyncio.to_thread(self.proc.stdout.readline)
        return self

    async def __aexit__(self, *exc: object) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.close()
        await asyncio.to_thread(self.proc.wait, 30)


async def bench_adapter(seed: int, n: int = 2000) -> dict[str, float]:
    """Microseconds per message: encode + publish, and decode, of a scan and an odometry."""
    office = load_map()
    scan, odom = _frames(seed)
    types = interfaces()
    port = free_port()
    async with (await ZenohTransport.open(ZenohConfig.loopback(port)) as bus,
                _Listener(port, "0/**")):
        robot = await Ros2Robot.open(bus, office.free, office.cell_size,
                                     Ros2RobotSettings(realtime=False), log=lambda _l: None)
        robot.begin(0.0)
        await bus.wait_for_subscribers(robot.publishers.scan.key, 10.0)
        ranges = np.asarray(scan.ranges, dtype=np.float32)
        pose = convert.OdomIntegrator()
        scan_cdr = types.encode(convert.LASER_SCAN, convert.laser_scan_of(scan))
        odom_cdr = types.encode(convert.ODOMETRY, convert.OdomIntegrator().odometry(odom))
        res = {
            "scan_beams": len(scan.ranges),
            "scan_bytes": len(scan_cdr),
            "odom_bytes": len(odom_cdr),
            "scan_encode_us": _per_call_us(
                lambda: robot.messages.scan_cdr(scan, 1.0, ranges), n),
            "odom_encode_us": _per_call_us(
                lambda: robot.messages.odom_cdr(pose, odom, 1.0), n),
            "scan_publish_us": await _paced_us(lambda: robot.publish_scan(scan, ranges), n),
            "odom_publish_us": await _paced_us(lambda: robot.publish_odom(odom), n),
            "period_publish_us": await _paced_us(lambda: robot.publish(odom, None), n),
            "scan_decode_us": _per_call_us(
                lambda: types.decode(convert.LASER_SCAN, scan_cdr), n),
            "odom_decode_us": _per_call_us(
                lambda: types.decode(convert.ODOMETRY, odom_cdr), n),
        }
        await robot.close()
    return res


async def _sim_rtf(sim_seconds: float, seed: int, ros2: bool,
                   subscriber: bool) -> tuple[float, float]:
    """Simulated seconds per wall second and per CPU second of this process (zenoh included)."""
    office = load_map()
    port = free_port()
    with OfficeWorld(office, np.random.default_rng(seed)) as world:
        async with (await ZenohTransport.open(ZenohConfig.loopback(port)) as bus,
                    _Listener(port, "**") if subscriber else contextlib.nullcontext()):
            robot = (await Ros2Robot.open(bus, office.free, office.cell_size,
                                          Ros2RobotSettings(realtime=False))
                     if ros2 else None)
            try:
                cpu0 = time.process_time()
                stats = await run_sim_node(bus, Keys("bench"), world,
                                           SimNodeSettings(max_sim_time=sim_seconds),
                                           ros=robot)
                cpu = time.process_time() - cpu0
            finally:
                if robot is not None:
                    await robot.close()
    return stats.real_time_factor, stats.sim_time / cpu


async def bench_rtf(sim_seconds: float, seed: int, repeats: int,
                    subscriber: bool = False) -> dict[str, Any]:
    """Real-time factors without and with ROS 2, interleaved; the best of each and the ratios.

    The best run of each mode is the one least disturbed by other load on the machine; the
    factor per CPU second is the steadier figure when the machine is shared.
    """
    runs: dict[str, list[tuple[float, float]]] = {"off": [], "on": []}
    for _ in range(repeats):
        runs["off"].append(await _sim_rtf(sim_seconds, seed, False, subscriber))
        runs["on"].append(await _sim_rtf(sim_seconds, seed, True, subscriber))
    res: dict[str, Any] = {"sim_seconds": sim_seconds, "repeats": repeats,
                           "subscriber": subscriber}
    for mode, got in runs.items():
        res[f"rtf_wall_{mode}"] = [w for w, _ in got]
        res[f"rtf_cpu_{mode}"] = [c for _, c in got]
        res[f"rtf_wall_{mode}_best"] = max(w for w, _ in got)
        res[f"rtf_cpu_{mode}_best"] = max(c for _, c in got)
    for kind in ("wall", "cpu"):
        res[f"ratio_{kind}"] = res[f"rtf_{kind}_on_best"] / res[f"rtf_{kind}_off_best"]
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sim-seconds", type=float, default=60.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--subscriber", action="store_true",
                    help="real-time factors with a subscriber to every key (ours and ROS 2's) "
                         "in another process, so every sample leaves the simulator")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    adapter = asyncio.run(bench_adapter(args.seed))
    rtf = asyncio.run(bench_rtf(args.sim_seconds, args.seed, args.repeats, args.subscriber))
    if args.json:
        print(json.dumps({"benchmark": "ros2", "seed": args.seed, "adapter": adapter, **rtf}))
        return
    print(f"ROS 2 adapter, per message (scan: {adapter['scan_beams']} beams, "
          f"{adapter['scan_bytes']} B; odometry: {adapter['odom_bytes']} B)\n")
    print("| message | encode (us) | encode + publish (us) | decode (us) |")
    print("|---|---:|---:|---:|")
    for name, msg in (("sensor_msgs/LaserScan", "scan"), ("nav_msgs/Odometry", "odom")):
        print(f"| {name} | {adapter[f'{msg}_encode_us']:.1f} | "
              f"{adapter[f'{msg}_publish_us']:.1f} | {adapter[f'{msg}_decode_us']:.1f} |")
    print(f"| a period without a sweep (/clock, /odom, /tf) | | "
          f"{adapter['period_publish_us']:.1f} | |")
    print(f"\nSimulator real-time factor, {args.sim_seconds:g} simulated s, best of "
          f"{args.repeats} (interleaved), free-running over zenoh on loopback, "
          f"{'a subscriber to every key' if args.subscriber else 'no subscriber'}\n")
    print("| mode | real-time factor (wall) | per CPU second | runs (wall) |")
    print("|---|---:|---:|---|")
    for name, mode in (("without --ros2", "off"), ("with --ros2", "on")):
        runs = ", ".join(f"x{v:.1f}" for v in rtf[f"rtf_wall_{mode}"])
        print(f"| {name} | x{rtf[f'rtf_wall_{mode}_best']:.1f} | "
              f"x{rtf[f'rtf_cpu_{mode}_best']:.1f} | {runs} |")
    wall, cpu = rtf["ratio_wall"], rtf["ratio_cpu"]
    print(f"| ratio (with / without) | {wall:.3f} | {cpu:.3f} | target >= {TARGET_RATIO}: "
          f"{'met' if min(wall, cpu) >= TARGET_RATIO else 'NOT met'} |")
    print(f"\nmachine load average (1 min): {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()

"""What watching costs: the Foxglove bridge per message, and the simulator with a live view and a
recorder attached vs without (issue 15's "Speed": ratio >= 0.9).

1. Bridge cost per message, in this process: `FoxgloveView` with its live server (no client)
   and an MCAP recording, given one bus sample as the bridge gives it (the raw payload logged
   as sent, then decoded and logged on the typed channels): a pose, a 360-ray scan, a belief.
   After the pairs, the whole bridge (thinning included) per sample of the first pair's
   recording, replayed at its recorded rate: the real mix of keys.
2. The whole simulated loop over zenoh (`bench_sim.bench_zenoh`: the pybullet simulator in a
   child process, navigation here, a tour with walkers), without and with a `monitor
   --foxglove --record` process on the same bus, alternating (without, with, without, with, ...)
   so load on the machine falls on both alike; the ratio is mean RTF with / mean RTF without.

   ``--compare DIR`` adds a third run to each round, the monitor of the source tree DIR (e.g.
   ``git archive COMMIT | tar -x -C DIR``): an earlier version side by side under the same load.

    .venv/bin/python benchmarks/bench_watch.py [--sim-seconds 60] [--pairs 2] [--n 2000]
        [--compare DIR]
"""

from __future__ import annotations

import argparse
import asyncio
import math
import statistics
import tempfile
import time
from pathlib import Path

from _loopback import free_port
from bench_sim import bench_zenoh

from assistant.watch.bridge import bridge
from assistant.watch.foxglove_view import FoxgloveView
from assistant.watch.recording import read_recording
from bus import codec
from bus.messages import Belief, Pose, Request, RequestProbability, Scan
from sim_world.office_map import load_map

TARGET_RATIO = 0.9


def samples() -> dict[str, tuple[str, bytes]]:
    pose = Pose(stamp=1.0, x=3.2, y=4.1, theta=0.3, cell=(6, 8),
                covariance=(1e-4, 0, 0, 0, 1e-4, 0, 0, 0, 1e-5), nis=1.2)
    scan = Scan(stamp=1.0, angle_min=-math.pi, angle_increment=2 * math.pi / 360,
                range_max=8.0, ranges=tuple(2.0 + (i % 17) * 0.1 for i in range(360)))
    people = ("alice", "bob", "carol", "dan")
    belief = Belief(
        stamp=1.0, task_id="d1", turn=3,
        marginals={"item": {"coke": 0.7, "coffee": 0.2, "soda": 0.1},
                   "room": {f"room{i}": 0.2 for i in range(1, 6)},
                   "person": {p: 0.25 for p in people}},
        top=tuple(RequestProbability(request=Request("coke", f"room{i}", p), probability=0.05)
                  for i in range(1, 6) for p in people[:2]),
        entropy=4.2)
    return {"pose": ("krr/robot1/pose", codec.encode(pose)),
            "scan 360 rays": ("krr/robot1/sim/scan", codec.encode(scan)),
            "belief": ("krr/robot1/belief", codec.encode(belief))}


def bridge_cost(n: int) -> dict[str, float]:
    out: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        view = FoxgloveView(load_map(None), serve=True, port=free_port(),
                            record=Path(tmp) / "bench.mcap")
        try:
            t = time.time_ns()
            for name, (key, payload) in samples().items():
                for _ in range(50):  # warm the channels
                    view.raw(key, payload, t)
                    view.message(codec.decode(payload), t)
                start = time.perf_counter()
                for i in range(n):
                    view.raw(key, payload, t + i)
                    view.message(codec.decode(payload), t + i)
                out[name] = (time.perf_counter() - start) / n * 1e6
        finally:
            view.close()
    return out


class _Replayed:
    """A raw subscription over recorded samples, in bursts (the bridge's pump takes them)."""

    def __init__(self, items: list[tuple[str, bytes]], burst: int = 20) -> None:
        self.items, self.burst, self.i, self.dropped = items, burst, 0, 0
        self.done = asyncio.Event()

    async def recv(self) -> tuple[str, bytes]:
        if self.i >= len(self.items):
            self.done.set()
            await asyncio.Event().wait()
        self.i += 1
        return self.items[self.i - 1]

    def take_ready(self) -> list[tuple[str, bytes]]:
        out = self.items[self.i:self.i + self.burst]
        self.i += len(out)
        return out

    async def close(self) -> None:
        pass


class _Reader:
    def __init__(self, sub: _Replayed) -> None:
        self.sub = sub

    def subscribe_raw(self, expr: str, **_: object) -> _Replayed:
        return self.sub


def bridge_mix_cost(recording: Path) -> tuple[int, float]:
    """CPU per sample of the whole bridge (thinning, decode, typed views, live server and MCAP)
    over a recorded run's real mix of keys, its clock advancing at the recorded rate."""
    rec = read_recording(recording)
    items = [(s.key, s.payload) for s in rec.samples]
    span_ns = (rec.samples[-1].log_time - rec.samples[0].log_time) if rec.samples else 0
    step = max(int(span_ns / max(len(items), 1)), 1)
    now = [time.time_ns()]

    def clock() -> int:
        now[0] += step
        return now[0]

    async def run(view: FoxgloveView) -> float:
        sub = _Replayed(items)
        stop = asyncio.Event()
        start = time.process_time()
        task = asyncio.create_task(bridge(_Reader(sub), "krr/**", view, stop, clock_ns=clock))
        await sub.done.wait()
        stop.set()
        await task
        return time.process_time() - start

    with tempfile.TemporaryDirectory() as tmp:
        view = FoxgloveView(load_map(None), serve=True, port=free_port(),
                            record=Path(tmp) / "mix.mcap")
        try:
            cpu = asyncio.run(run(view))
        finally:
            view.close()
    return len(items), cpu / max(len(items), 1) * 1e6


def monitor_argv(record: Path) -> tuple[str, ...]:
    """A live view with a recorder to `record`, on a free port (what a pair's run attaches)."""
    return ("monitor", "--foxglove", "--port", str(free_port()), "--record", str(record),
            "--robot", "bench", "--json")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sim-seconds", type=float, default=60.0)
    ap.add_argument("--pairs", type=int, default=2)
    ap.add_argument("--n", type=int, default=2000)
    ap.add_argument("--compare", type=Path, metavar="DIR",
                    help="also attach the monitor of the source tree DIR, in every round")
    args = ap.parse_args()
    for name, us in bridge_cost(args.n).items():
        print(f"bridge cost per message, {name}: {us:.1f} us (raw + decode + typed, "
              "live server and MCAP sink on)")
    without: list[float] = []
    with_view: list[float] = []
    with_other: list[float] = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.pairs):
            a = asyncio.run(bench_zenoh(args.sim_seconds, i))
            without.append(a["rtf_wall"])
            b = asyncio.run(bench_zenoh(args.sim_seconds, i,
                                        attach=(monitor_argv(Path(tmp) / f"run{i}.mcap"),)))
            with_view.append(b["rtf_wall"])
            print(f"pair {i + 1}: RTF x{a['rtf_wall']:.1f} without, x{b['rtf_wall']:.1f} with "
                  f"the live view and a recorder ({b['tasks_succeeded']}/{b['tasks_done']} "
                  f"tasks succeeded); the simulator {b['cpu_s_sim_process']:.1f} CPU s, "
                  f"navigation {b['cpu_s_nav_process']:.1f}, the monitor "
                  f"{b['cpu_s_attached_timed']:.2f} while timed ({b['cpu_s_attached']:.1f} "
                  "with its start-up)")
            if args.compare is not None:
                other = monitor_argv(Path(tmp) / f"other{i}.mcap")
                old = asyncio.run(bench_zenoh(args.sim_seconds, i, attach=(other,),
                                              attach_root=args.compare.resolve()))
                with_other.append(old["rtf_wall"])
                print(f"pair {i + 1}: RTF x{old['rtf_wall']:.1f} with {args.compare}'s monitor "
                      f"(its CPU {old['cpu_s_attached_timed']:.2f} s while timed)")
        n, us = bridge_mix_cost(Path(tmp) / "run0.mcap")
        print(f"the bridge over pair 1's recording ({n} samples, its mix of keys and rate): "
              f"{us:.1f} us CPU a sample (thinning, decode, typed views, server and MCAP)")
    if with_other:
        print(f"real-time factor with {args.compare}'s monitor / without: "
              f"{statistics.mean(with_other) / statistics.mean(without):.3f}")
    ratio = statistics.mean(with_view) / statistics.mean(without)
    print(f"real-time factor with / without: {ratio:.3f} (target >= {TARGET_RATIO}: "
          f"{'met' if ratio >= TARGET_RATIO else 'NOT met'})")


if __name__ == "__main__":
    main()

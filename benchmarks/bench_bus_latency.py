"""Bus latency: a `Pose` published in one process until it is decoded by a subscriber in another.

Three ways, same message and rate:

* ``zenoh``      ZenohTransport -> ZenohTransport in a child process over loopback TCP (what the
                 runtime and the simulator use: encode, zenoh, callback hand-off to the child's
                 asyncio loop, decode). Target (issue 5): p99 < 2 ms.
* ``zenoh-raw``  the floor: the same session's raw zenoh subscriber callback in the child,
                 bytes only (no hand-off, no decode).
* ``memory``     MemoryTransport in one process (encode, hub, decode), the in-process reference.
* ``pipe``       the machine's floor: the same paced stamps as 8 bytes over an OS pipe to a child
                 process blocked in read() (no bus at all). No bus can beat this tail here.
* ``tcp``        the same over a bare TCP loopback socket (TCP_NODELAY), what zenoh's link is.

Beside them, the scheduling stalls of the machine itself: a busy loop in this process timing
its own gaps (any gap over 0.5 ms is time the OS took the CPU away).

It also times liveliness: how long after a child holding a token is SIGKILLed (the simulator
dying) the parent's `watch_liveliness` reports it gone (issue 6 wants under a second).

CPU per message (whole process, zenoh's threads included) is printed beside the latencies: it
does not depend on how busy the machine is, while the tails (p99, max) on a shared machine are
mostly the OS scheduling other work. The send time travels in ``Pose.stamp`` as CLOCK_MONOTONIC
seconds (``time.perf_counter`` is system-wide on Linux, so both processes read the same clock).

    .venv/bin/python benchmarks/bench_bus_latency.py [--n 2000] [--rate 500] [--json]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from _loopback import free_port

from bus import codec
from bus.config import ZenohConfig
from bus.keys import Keys
from bus.memory import MemoryHub, MemoryTransport
from bus.messages import Pose
from bus.zenoh_transport import ZenohTransport

KEY = Keys().pose
ROOT = Path(__file__).resolve().parents[1]


def pose(stamp: float, i: int) -> Pose:
    return Pose(stamp=stamp, x=float(i % 30), y=2.0, theta=0.1, cell=(i % 30, 2),
                covariance=(1e-4, 0.0, 0.0, 0.0, 1e-4, 0.0, 0.0, 0.0, 1e-3))


def stats(lat_s: list[float], warmup: int) -> dict[str, float]:
    a = np.asarray(lat_s[warmup:]) * 1e3
    return {
        "n": int(a.size),
        "p50_ms": float(np.percentile(a, 50)),
        "p90_ms": float(np.percentile(a, 90)),
        "p99_ms": float(np.percentile(a, 99)),
        "max_ms": float(a.max()),
        "mean_ms": float(a.mean()),
    }


# --- child: the subscriber in another process ------------------------------------------------


async def child(port: int, n: int, raw: bool) -> None:
    lat: list[float] = []
    cpu0 = 0.0
    async with await ZenohTransport.open(ZenohConfig.loopback(port)) as bus:
        if raw:
            done = asyncio.Event()
            loop = asyncio.get_running_loop()

            def on_sample(sample: object) -> None:
                now = time.perf_counter()
                obj = json.loads(sample.payload.to_bytes())  # type: ignore[attr-defined]
                lat.append(now - obj["stamp"])
                if len(lat) == n:
                    loop.call_soon_threadsafe(done.set)

            zsub = bus.session.declare_subscriber(KEY, on_sample)
            print("ready", flush=True)
            cpu0 = time.process_time()
            await asyncio.wait_for(done.wait(), 120)
            zsub.undeclare()
        else:
            sub = bus.subscribe(KEY, expected=Pose, maxsize=n + 10)
            print("ready", flush=True)
            cpu0 = time.process_time()

            async def consume() -> None:
                async for _, msg in sub:  # how nodes consume (no per-message timer)
                    lat.append(time.perf_counter() - msg.stamp)  # type: ignore[union-attr]
                    if len(lat) == n:
                        return

            await asyncio.wait_for(consume(), 120)
        cpu = time.process_time() - cpu0
    print(json.dumps({"lat": lat, "cpu_s": cpu}), flush=True)


def floor_child(kind: str, where: int, n: int) -> None:
    """Read n 8-byte stamps from a pipe fd or a TCP port on loopback; print the latencies."""
    if kind == "pipe":
        read = os.fdopen(where, "rb", buffering=0).read
    else:
        conn = socket.create_connection(("127.0.0.1", where))
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        read = conn.recv
    lat: list[float] = []
    buf = b""
    while len(lat) < n:
        chunk = read(4096)
        if not chunk:
            break
        buf += chunk
        now = time.perf_counter()
        while len(buf) >= 8:
            lat.append(now - struct.unpack("d", buf[:8])[0])
            buf = buf[8:]
    print(json.dumps({"lat": lat}), flush=True)


def run_floor(kind: str, n: int, rate: float) -> list[float]:
    """Latencies (s) of paced 8-byte stamps over a pipe or TCP loopback to a child process."""
    srv = None
    if kind == "pipe":
        r, w = os.pipe()
        where, fds = r, (r,)
    else:
        srv = socket.create_server(("127.0.0.1", 0))
        where, fds = int(srv.getsockname()[1]), ()
    proc = subprocess.Popen([sys.executable, __file__, "--floor-child", kind, str(where),
                             "--n", str(n)], stdout=subprocess.PIPE, text=True, pass_fds=fds,
                            cwd=ROOT)
    try:
        if srv is not None:
            conn, _ = srv.accept()
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            write = conn.sendall
        else:
            os.close(r)
            write = os.fdopen(w, "wb", buffering=0).write
        time.sleep(0.3)  # the child is blocked reading by now
        period = 1.0 / rate
        start = time.perf_counter()
        for i in range(n):
            delay = start + i * period - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            write(struct.pack("d", time.perf_counter()))
        assert proc.stdout is not None
        lat: list[float] = json.loads(proc.stdout.readline())["lat"]
        return lat
    finally:
        proc.kill()
        proc.wait()
        if srv is not None:
            srv.close()


def stalls(seconds: float = 3.0, gap_s: float = 0.5e-3) -> dict[str, float]:
    """Gaps in a busy loop: how often and how long the OS took this process off the CPU."""
    gaps: list[float] = []
    t0 = last = time.perf_counter()
    while last - t0 < seconds:
        now = time.perf_counter()
        if now - last > gap_s:
            gaps.append(now - last)
        last = now
    g = np.asarray(gaps or [0.0]) * 1e3
    return {"seconds": seconds, "gaps_over_0_5ms": len(gaps), "over_2ms": int((g > 2).sum()),
            "lost_ms": float(g.sum()), "max_ms": float(g.max())}


async def token_child(port: int) -> None:
    async with await ZenohTransport.open(ZenohConfig.loopback(port)) as bus:
        await bus.declare_token(Keys().alive("sim"))
        print("ready", flush=True)
        await asyncio.sleep(120)


# --- parent: the publisher -------------------------------------------------------------------


async def run_liveliness(trials: int) -> list[float]:
    """Seconds from SIGKILL of a token holder to the watcher's "gone" event, per trial."""
    port = free_port()
    out: list[float] = []
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    async with await ZenohTransport.open(ZenohConfig.loopback(port)) as bus:
        watch = bus.watch_liveliness(Keys().alive_all)
        for _ in range(trials):
            proc = subprocess.Popen([sys.executable, __file__, "--token-child", str(port)],
                                    stdout=subprocess.PIPE, text=True, env=env, cwd=ROOT)
            try:
                event = await watch.recv(30)
                if not event.alive:
                    raise RuntimeError(f"unexpected event {event}")
                start = time.perf_counter()
                proc.kill()
                event = await watch.recv(30)
                out.append(time.perf_counter() - start)
                if event.alive:
                    raise RuntimeError(f"unexpected event {event}")
            finally:
                proc.kill()
                proc.wait()
    return out


async def paced_publish(bus: ZenohTransport | MemoryTransport, n: int, rate: float) -> None:
    period = 1.0 / rate
    start = time.perf_counter()
    for i in range(n):
        target = start + i * period
        delay = target - time.perf_counter()
        if delay > 0:
            await asyncio.sleep(delay)  # pacing, not synchronisation
        await bus.publish(KEY, pose(time.perf_counter(), i))


async def run_zenoh(n: int, rate: float, raw: bool) -> tuple[list[float], float, float]:
    """Latencies (s), publisher CPU and subscriber CPU (s, whole process incl. zenoh threads)."""
    port = free_port()
    async with await ZenohTransport.open(ZenohConfig.loopback(port)) as bus:
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        args = [sys.executable, __file__, "--child", str(port), "--n", str(n)]
        proc = subprocess.Popen([*args, *(["--raw"] if raw else [])], stdout=subprocess.PIPE,
                                text=True, env=env, cwd=ROOT)
        try:
            assert proc.stdout is not None
            line = await asyncio.wait_for(asyncio.to_thread(proc.stdout.readline), 30)
            if line.strip() != "ready":
                raise RuntimeError(f"child failed to start: {line!r}")
            if not await bus.wait_for_subscribers(KEY, 10):
                raise RuntimeError("child subscriber never matched")
            cpu0 = time.process_time()
            await paced_publish(bus, n, rate)
            pub_cpu = time.process_time() - cpu0
            out = json.loads(await asyncio.wait_for(asyncio.to_thread(proc.stdout.readline), 120))
            return out["lat"], pub_cpu, out["cpu_s"]
        finally:
            proc.kill()
            proc.wait()


async def run_memory(n: int, rate: float) -> list[float]:
    hub = MemoryHub()
    lat: list[float] = []
    async with MemoryTransport(hub) as pub, MemoryTransport(hub) as subt:
        sub = subt.subscribe(KEY, expected=Pose, maxsize=n + 10)

        async def consume() -> None:
            async for _, msg in sub:
                lat.append(time.perf_counter() - msg.stamp)  # type: ignore[union-attr]
                if len(lat) == n:
                    return

        task = asyncio.create_task(consume())
        await paced_publish(pub, n, rate)
        await asyncio.wait_for(task, 60)
    return lat


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=2000, help="messages per run (default 2000)")
    p.add_argument("--rate", type=float, default=500.0, help="messages per second (default 500)")
    p.add_argument("--warmup", type=int, default=100, help="first messages not counted")
    p.add_argument("--json", action="store_true", help="one JSON object instead of a table")
    p.add_argument("--child", type=int, metavar="PORT", help=argparse.SUPPRESS)
    p.add_argument("--raw", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--token-child", type=int, metavar="PORT", help=argparse.SUPPRESS)
    p.add_argument("--floor-child", nargs=2, metavar=("KIND", "WHERE"), help=argparse.SUPPRESS)
    p.add_argument("--kills", type=int, default=5, help="liveliness trials (default 5)")
    args = p.parse_args()
    if args.token_child is not None:
        asyncio.run(token_child(args.token_child))
        return 0
    if args.floor_child is not None:
        floor_child(args.floor_child[0], int(args.floor_child[1]), args.n)
        return 0
    if args.child is not None:
        asyncio.run(child(args.child, args.n, args.raw))
        return 0
    size = len(codec.encode(pose(0.0, 0)))
    results: dict[str, dict[str, float]] = {}
    for name, raw in (("zenoh", False), ("zenoh-raw", True)):
        lat, pub_cpu, sub_cpu = asyncio.run(run_zenoh(args.n, args.rate, raw=raw))
        results[name] = {**stats(lat, args.warmup), "pub_cpu_us": pub_cpu / args.n * 1e6,
                         "sub_cpu_us": sub_cpu / args.n * 1e6}
    results["memory"] = stats(asyncio.run(run_memory(args.n, args.rate)), args.warmup)
    for kind in ("pipe", "tcp"):
        results[kind] = stats(run_floor(kind, args.n, args.rate), args.warmup)
    machine = stalls()
    gone = np.asarray(asyncio.run(run_liveliness(args.kills))) * 1e3
    liveliness = {"trials": int(gone.size), "median_ms": float(np.median(gone)),
                  "max_ms": float(gone.max())}
    ok = results["zenoh"]["p99_ms"] < 2.0
    load = os.getloadavg()[0]  # tails are OS scheduling on a shared machine: say how busy it was
    if args.json:
        print(json.dumps({"benchmark": "bus_latency", "payload_bytes": size, "rate_hz": args.rate,
                          "cpus": os.cpu_count(), "load_1min": load, "results": results,
                          "killed_process_noticed": liveliness, "busy_loop_stalls": machine,
                          "target_p99_ms": 2.0, "meets_target": ok}))
        return 0
    print(f"Pose ({size} B JSON) at {args.rate:g} Hz, {args.n} messages ({args.warmup} warm-up); "
          f"{os.cpu_count()} CPUs, 1-min load {load:.1f}")
    print(f"{'transport':<11} {'p50 ms':>8} {'p90 ms':>8} {'p99 ms':>8} {'max ms':>8} "
          f"{'pub CPU us':>10} {'sub CPU us':>10}")
    for name, r in results.items():
        cpu = (f"{r['pub_cpu_us']:10.1f} {r['sub_cpu_us']:10.1f}" if "pub_cpu_us" in r
               else f"{'-':>10} {'-':>10}")
        print(f"{name:<11} {r['p50_ms']:8.3f} {r['p90_ms']:8.3f} {r['p99_ms']:8.3f} "
              f"{r['max_ms']:8.3f} {cpu}")
    z, zraw, mem, pipe, tcp = (results[k] for k in ("zenoh", "zenoh-raw", "memory", "pipe", "tcp"))
    print(f"zenoh p99 / target 2 ms: {z['p99_ms'] / 2.0:.2f} ({'meets' if ok else 'MISSES'} "
          f"target); zenoh / zenoh-raw p50: {z['p50_ms'] / zraw['p50_ms']:.1f}x; "
          f"zenoh / memory p50: {z['p50_ms'] / mem['p50_ms']:.1f}x; "
          f"zenoh-raw / tcp p99: {zraw['p99_ms'] / tcp['p99_ms']:.1f}x")
    floor = min(pipe["p99_ms"], tcp["p99_ms"])
    above = " (above the 2 ms target itself)" if floor >= 2 else ""
    print(f"machine: a busy loop lost {machine['lost_ms']:.0f} ms of {machine['seconds']:g} s to "
          f"{machine['gaps_over_0_5ms']} stalls over 0.5 ms ({machine['over_2ms']} over 2 ms, "
          f"longest {machine['max_ms']:.1f} ms); between two processes with no bus, a pipe has "
          f"p99 {pipe['p99_ms']:.2f} ms and TCP on loopback {tcp['p99_ms']:.2f} ms{above}")
    print(f"liveliness: a SIGKILLed token holder is reported gone after "
          f"{liveliness['median_ms']:.1f} ms median, {liveliness['max_ms']:.1f} ms max "
          f"({liveliness['trials']} kills; target < 1000 ms)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Runtime speed and memory: `krr-assistant run --sim grid --script` with N deliveries.

Prints (1) the latency from taking a typed answer to printing the robot's next question, read
off the runtime's own JSON stamps (target < 50 ms), and (2) the runtime's resident memory after
the first 100 deliveries and after all N (target: growth under 10 %).

    .venv/bin/python benchmarks/bench_runtime.py [--deliveries 1000]

The legs are driven in the grid simulator (``--sim grid``): a thousand pybullet deliveries
would take hours and measure the physics, not the runtime.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _loopback import free_port


def rss_mib(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


ANSWERS = ["a coke for bob to office two"] + ["yes"] * 10


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--deliveries", type=int, default=1000)
    args = ap.parse_args()
    n = args.deliveries
    with tempfile.TemporaryDirectory() as tmp:
        state = Path(tmp) / "state"
        subprocess.run([sys.executable, "-m", "assistant.cli", "learn", "--episodes", "300",
                        "--state-dir", str(state)], check=True, capture_output=True)
        script = Path(tmp) / "script.txt"
        script.write_text("\n".join(ANSWERS * n) + "\n")
        proc = subprocess.Popen(
            [sys.executable, "-m", "assistant.cli", "run", "--json", "--sim", "grid",
             "--script", str(script), "--tts", "none", "--no-learn", "--state-dir", str(state),
             "--bus-port", str(free_port())],
            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        assert proc.stdout is not None
        outcomes = 0
        rss: dict[int, float] = {}
        typed_t: float | None = None
        latencies: list[float] = []
        start = time.perf_counter()
        for raw in proc.stdout:
            try:
                doc = json.loads(raw)
            except ValueError:
                continue
            ev = doc.get("event")
            if ev == "typed":
                typed_t = float(doc["t"])
            elif ev == "say" and typed_t is not None and str(doc.get("text", "")).endswith("?"):
                latencies.append(float(doc["t"]) - typed_t)
                typed_t = None
            elif ev == "outcome":
                outcomes += 1
                if outcomes in (1, 100, n):
                    rss[outcomes] = rss_mib(proc.pid)
                if outcomes % 100 == 0:
                    print(f"  {outcomes} deliveries, RSS {rss_mib(proc.pid):.1f} MiB",
                          file=sys.stderr)
        proc.wait()
        wall = time.perf_counter() - start
    lat = np.array(latencies) * 1000
    print(f"deliveries: {outcomes} in {wall:.1f} s ({outcomes / wall:.1f} per s)")
    print(f"typed answer -> next question: median {np.median(lat):.2f} ms, "
          f"p99 {np.percentile(lat, 99):.2f} ms, max {lat.max():.2f} ms "
          f"(target < 50 ms; {len(lat)} turns)")
    if 100 in rss and n in rss:
        growth = (rss[n] - rss[100]) / rss[100] * 100
        print(f"RSS after 1: {rss.get(1, float('nan')):.1f} MiB, after 100: {rss[100]:.1f} MiB,"
              f" after {n}: {rss[n]:.1f} MiB; growth after the first hundred {growth:+.1f} % "
              "(target < 10 %)")
    return 0 if proc.returncode == 0 else 1


if __name__ == "__main__":
    sys.exit(main())

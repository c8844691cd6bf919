"""Runtime speed and memory: `krr-assistant run --sim grid` with N typed deliveries.

A truthful typed person (this script, on the runtime's stdin) asks for a request, answers every
question the robot asks, and asks for the next when a delivery ends. Requests cycle through the
30 of the default office, a quarter each naming all three slots, the item only, item and room,
and room and person, so the robot has questions to ask. Prints (1) the latency from writing a
typed answer to the runtime's stdin to the runtime printing its next question (its JSON stamps
and this script share `time.monotonic`; an answer the robot follows with a serve is not
counted; target < 50 ms), and (2) the runtime's resident memory after the first 100 deliveries and
after all N (target: growth under 10 %).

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


ITEMS, ROOMS, PERSONS = ("coke", "coffee", "soda"), tuple(f"room{i}" for i in range(1, 6)), (
    "john", "bob")
def requests(n: int) -> list[tuple[tuple[str, str, str], str]]:
    """N (truth, opening sentence) pairs: the 30 requests in turn, four ways of naming them."""
    from speech.phrases import request_sentence

    every = [(i, r, p) for i in ITEMS for r in ROOMS for p in PERSONS]
    out = []
    for k in range(n):
        i, r, p = every[k % len(every)]
        named = ((i, r, p), (i, None, None), (i, r, None), (None, r, p))[k % 4]
        out.append(((i, r, p), request_sentence(*named, template=k)))
    return out


class Person:
    """Answers the robot truthfully (`assistant.dialog.actions.truthful_typed_answer`)."""

    def __init__(self) -> None:
        from speech.phrases import PhraseIndex
        from speech.protocols import Vocabulary

        self.index = PhraseIndex.build(Vocabulary(ITEMS, ROOMS, PERSONS))
        self.truth: dict[str, str] = {}

    def answer(self, question: str) -> str:
        from assistant.dialog.actions import truthful_typed_answer

        return truthful_typed_answer(question, self.truth, self.index)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--deliveries", type=int, default=1000)
    args = ap.parse_args()
    n = args.deliveries
    todo = requests(n)
    person = Person()
    with tempfile.TemporaryDirectory() as tmp:
        state = Path(tmp) / "state"
        subprocess.run([sys.executable, "-m", "assistant.cli", "learn", "--episodes", "300",
                        "--state-dir", str(state)], check=True, capture_output=True)
        proc = subprocess.Popen(
            [sys.executable, "-m", "assistant.cli", "run", "--json", "--sim", "grid",
             "--tts", "none", "--no-learn", "--state-dir", str(state),
             "--bus-port", str(free_port())],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        assert proc.stdout is not None and proc.stdin is not None
        stdin = proc.stdin

        def send(line: str) -> None:
            stdin.write(line + "\n")
            stdin.flush()

        def next_request() -> None:
            if todo:
                truth, sentence = todo.pop(0)
                person.truth = dict(zip(("item", "room", "person"), truth, strict=True))
                send(sentence)
            else:
                stdin.close()

        outcomes = 0
        questions = 0
        rss: dict[int, float] = {}
        typed_t: float | None = None
        latencies: list[float] = []
        start = time.perf_counter()
        for raw in proc.stdout:
            try:
                doc = json.loads(raw)
            except ValueError:
                continue
            ev, text = doc.get("event"), str(doc.get("text", ""))
            if ev == "say" and text.endswith("?") and "help you" not in text:
                if typed_t is not None:
                    latencies.append(float(doc["t"]) - typed_t)
                    typed_t = None
                questions += 1
                send(person.answer(text))
                typed_t = time.monotonic()  # the runtime stamps with the same clock
            elif ev == "say":  # the answer led to a serve, not to another question
                typed_t = None
            elif ev == "info" and text.startswith("ready"):
                next_request()
            elif ev == "outcome":
                outcomes += 1
                if outcomes in (1, 100, n):
                    rss[outcomes] = rss_mib(proc.pid)
                if outcomes % 100 == 0:
                    print(f"  {outcomes} deliveries, RSS {rss_mib(proc.pid):.1f} MiB",
                          file=sys.stderr)
                next_request()
        proc.wait()
        wall = time.perf_counter() - start
    lat = np.array(latencies) * 1000
    print(f"deliveries: {outcomes} in {wall:.1f} s ({outcomes / wall:.1f} per s), "
          f"{questions / max(outcomes, 1):.2f} questions each")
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

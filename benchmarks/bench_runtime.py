"""Runtime speed and memory: `krr-assistant run --sim grid` with N typed deliveries.

A truthful typed person (this script, on the runtime's stdin,
`assistant.dialog.actions.truthful_typed_answer`) asks for a request, answers every question the
robot asks, and asks for the next when a delivery ends. Requests cycle through the 30 of the
default office, a quarter each naming all three slots, the item only, item and room,
and room and person, so the robot has questions to ask. Prints (1) the latency from writing a
typed answer to the runtime's stdin to the runtime printing its next question (its JSON stamps
and this script share `time.monotonic`; an answer the robot follows with a serve is not
counted; target < 50 ms), and (2) the runtime's resident memory after the first 100 deliveries and
after all N (target: growth under 10 %).

    .venv/bin/python benchmarks/bench_runtime.py [--deliveries 1000]
    .venv/bin/python benchmarks/bench_runtime.py --first-reply 20

``--first-reply N`` prints instead the row "first reply while idle learning runs": N fully
named typed requests, each sent a random 0-2 s after a learning session started (so some meet
the session running, some the re-solve that follows it), the time from writing the request to
the robot's first line, median and max (target: max < 0.3 s); beside it the same N requests to
a runtime with ``--no-learn``. Sessions are of `FIRST_REPLY_CHUNK` episodes: at the runtime's
default of 20 a quiet machine runs a session and its re-solve in about 0.6 s, and idle
learning converges (every task practised, no session starts again) after 15 sessions, before
20 requests have met one.

The legs are driven in the grid simulator (``--sim grid``): a thousand pybullet deliveries
would take hours and measure the physics, not the runtime.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import queue
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
from _loopback import free_port

from assistant.dialog.actions import truthful_typed_answer
from reasoning.kb import KnowledgeBase
from sim_world.office_map import load_map
from speech.phrases import PhraseIndex, request_sentence

FIRST_REPLY_CHUNK = 5
"""Episodes per idle-learning session in the first-reply row (`run --learn-chunk`)."""


def rss_mib(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def requests(kb: KnowledgeBase, n: int) -> Iterator[tuple[dict[str, str], str]]:
    """N (truth, opening sentence) pairs: the knowledge base's requests in turn, named four ways
    (all three slots, the item only, item and room, room and person)."""
    every = [(r.item, r.room, r.person) for r in kb.requests()]
    for k in range(n):
        i, r, p = every[k % len(every)]
        named = ((i, r, p), (i, None, None), (i, r, None), (None, r, p))[k % 4]
        yield {"item": i, "room": r, "person": p}, request_sentence(*named, template=k)


def first_replies(state: Path, n: int, learn: bool, seed: int = 0) -> list[float]:
    """Seconds from typing a request to the robot's first line, for `n` requests (docstring)."""
    kb = KnowledgeBase.load(load_map())
    index = PhraseIndex.build(kb.vocabulary)
    every = [(r.item, r.room, r.person) for r in kb.requests()]
    rng = np.random.default_rng(seed)
    argv = [sys.executable, "-m", "assistant.cli", "run", "--json", "--sim", "grid", "--tts",
            "none", "--state-dir", str(state), "--bus-port", str(free_port())]
    learning = ["--learn-chunk", str(FIRST_REPLY_CHUNK)] if learn else ["--no-learn"]
    proc = subprocess.Popen([*argv, *learning], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    assert proc.stdout is not None and proc.stdin is not None
    out: queue.Queue[dict[str, object] | None] = queue.Queue()

    def read() -> None:
        assert proc.stdout is not None
        for raw in proc.stdout:
            with contextlib.suppress(ValueError):
                out.put(json.loads(raw))
        out.put(None)

    threading.Thread(target=read, daemon=True).start()

    def until(pred: Callable[[dict[str, object]], bool]) -> dict[str, object]:
        while True:
            doc = out.get(timeout=300)
            if doc is None:
                raise RuntimeError("the runtime ended early")
            if pred(doc):
                return doc
            if learn and doc.get("finished"):
                proc.kill()
                raise RuntimeError(f"idle learning ended ({doc['ended']}) after {len(replies)} "
                                   f"of {n} requests: no session left for the rest to meet")

    def send(line: str) -> None:
        assert proc.stdin is not None
        proc.stdin.write(line + "\n")
        proc.stdin.flush()

    until(lambda d: str(d.get("text", "")).startswith("ready"))
    replies: list[float] = []
    for k in range(n):
        if learn:
            until(lambda d: d.get("event") == "learning")
        time.sleep(float(rng.uniform(0.0, 2.0)) if learn else 0.6)
        truth = dict(zip(("item", "room", "person"), every[k % len(every)], strict=True))
        send(request_sentence(truth["item"], truth["room"], truth["person"], template=k))
        typed = time.monotonic()  # the runtime stamps with the same clock
        first = True
        while True:
            doc = until(lambda d: d.get("event") in ("say", "outcome"))
            if doc["event"] == "outcome":
                break
            if first:
                replies.append(float(str(doc["t"])) - typed)
                first = False
            text = str(doc["text"])
            if text.endswith("?"):
                send(truthful_typed_answer(text, truth, index))
    proc.stdin.close()
    proc.wait(timeout=120)
    return replies


def first_reply_row(n: int) -> int:
    """The row "first reply while idle learning runs", beside ``--no-learn``."""
    with tempfile.TemporaryDirectory() as tmp:
        state = Path(tmp) / "state"
        subprocess.run([sys.executable, "-m", "assistant.cli", "learn", "--episodes", "300",
                        "--state-dir", str(state)], check=True, capture_output=True)
        print("| runtime | requests | first reply median (ms) | max (ms) |")
        print("|---|---|---|---|")
        for name, learn in (("while idle learning runs", True), ("--no-learn", False)):
            lat = np.array(first_replies(state, n, learn)) * 1000
            print(f"| {name} | {len(lat)} | {np.median(lat):.1f} | {lat.max():.1f} |",
                  flush=True)
    print("target: max < 300 ms while learning")
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--deliveries", type=int, default=1000)
    ap.add_argument("--first-reply", type=int, default=0, metavar="N",
                    help="only the row 'first reply while idle learning runs', N requests")
    args = ap.parse_args()
    if args.first_reply:
        return first_reply_row(args.first_reply)
    n = args.deliveries
    kb = KnowledgeBase.load(load_map())  # the default office `run` talks about
    index = PhraseIndex.build(kb.vocabulary)
    todo = requests(kb, n)
    truth: dict[str, str] = {}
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
            nxt = next(todo, None)
            if nxt is None:
                stdin.close()
                return
            truth.update(nxt[0])
            send(nxt[1])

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
                send(truthful_typed_answer(text, truth, index))
                typed_t = time.monotonic()  # the runtime stamps with the same clock
            elif ev == "say":  # the answer led to a serve, not to another question
                typed_t = None
            elif ev == "info" and text.startswith("ready"):
                next_request()
            elif ev == "outcome":
                outcomes += 1
                questions += int(doc["questions"])  # the runtime's count: no arrival check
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

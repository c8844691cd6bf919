"""Spoken-turn latency of `krr-assistant run --mic`, measured in the virtual room.

The room (`tests.fixtures.room`: a private PulseAudio daemon, a pipe source fed in real time,
a null sink recorded) hosts the real runtime (`--mic --sim grid --tts pyttsx3 --no-learn`,
pocketsphinx listening). A truthful person (`tests.fixtures.person.TypedPerson`) speaks each
request and answer with espeak-ng: after the robot has finished its question on most turns,
and on every `--barge-every`-th question as soon as the question is heard, cutting it off.
Prints, from the feed's stamps and the loudspeaker's recording (one monotonic clock):

1. reply latency: the end of the person's utterance (its last audible sample written to the
   mouth) to the first sample of the robot's next sentence in the recording; median and p95
   over at least `--turns` answers (target: p95 < 0.8 s);
2. barge-in reaction: the onset of the person's speech to the last sample of the robot's cut-off
   question in the recording (target: p95 < 0.3 s).

    .venv/bin/python -m benchmarks.bench_mic [--turns 24] [--barge-ins 12]
"""

from __future__ import annotations

import argparse
import asyncio
import sys
import tempfile
from pathlib import Path

import numpy as np

from tests.fixtures.net import free_port
from tests.fixtures.person import TypedPerson
from tests.fixtures.room import HAVE_PULSEAUDIO, SKIP_REASON, Room, Said
from tests.integration.runtime.runtime_harness import (
    RuntimeProcess,
    is_question,
    open_hub,
)

TRUTHS = [("coke", "room2", "bob"), ("coffee", "room1", "john"), ("soda", "room3", "bob"),
          ("coke", "room4", "john"), ("coffee", "room5", "bob")]
# The openings name one or two slots, so the robot has questions to ask.
OPENINGS = ["a {item} please", "a {item} for {person}", "please bring a {item} to office {n}"]
NUMBERS = {"room1": "one", "room2": "two", "room3": "three", "room4": "four", "room5": "five"}


def _opening(k: int, truth: tuple[str, str, str]) -> str:
    item, room, person = truth
    return OPENINGS[k % len(OPENINGS)].format(item=item, person=person, n=NUMBERS[room])


async def session(room: Room, turns: int, barge_ins: int, barge_every: int,
                  state: Path) -> tuple[list[float], list[float], list[str]]:
    """Run deliveries until enough turns and barge-ins were measured."""
    said: list[Said] = []  # utterances said into silence (their replies are timed)
    cuts: list[tuple[Said, float]] = []  # (barging utterance, when its question was printed)
    notes: list[str] = []
    port = free_port()
    async with await open_hub(port):
        rt = RuntimeProcess(["--mic", "--sim", "grid", "--asr", "pocketsphinx", "--tts",
                             "pyttsx3", "--no-learn"], port, state, env=room.env)
        await rt.start(stdin=True)
        ready = await rt.wait_event(lambda d: d.get("event") == "info"
                                    and str(d.get("text", "")).startswith("ready"), timeout=300)
        k = questions = says = voices = 0
        person = TypedPerson(TRUTHS[0])
        said.append(room.say(_opening(k, person.truth)))
        pending: tuple[str, str] | None = None  # (answer, question) said once it was heard
        barge: tuple[str, float, int] | None = None  # (answer, question's t, says before it)
        tasks: list[asyncio.Task[None]] = []

        async def cut_in(answer: str, asked: float, after: float) -> None:
            # the question itself is playing now (every earlier sentence has ended)
            await asyncio.to_thread(room.wait_sound, after)
            cuts.append((room.say(answer), asked))

        async for _, doc in rt.follow(rt.lines.index(ready) + 1):
            event = doc.get("event")
            if event == "outcome":
                if doc.get("state") != "done":
                    notes.append(f"delivery {k + 1}: {doc.get('state')}")
                if len(said) >= turns and len(cuts) >= barge_ins:
                    break
                k += 1
                person = TypedPerson(TRUTHS[k % len(TRUTHS)])
                said.append(room.say(_opening(k, person.truth)))
            elif event == "say":
                says += 1
                if is_question(doc):
                    questions += 1
                    answer = person.reply(str(doc["text"]))
                    if questions % barge_every == 0:
                        barge = (answer, float(doc["t"]), says - 1)
                    else:
                        pending = (answer, str(doc["text"]))
            elif event == "voice":
                voices += 1
                if pending is not None and doc.get("text") == pending[1]:
                    said.append(room.say(pending[0]))
                    pending = None
            if barge is not None and voices >= barge[2]:
                tasks.append(asyncio.create_task(cut_in(barge[0], barge[1], barge[1])))
                barge = None
        await asyncio.gather(*tasks)
        rt.interrupt()
        await rt.wait(timeout=60)
    await asyncio.sleep(0.5)
    sounds = room.sounds()
    for utterance in said + [c for c, _ in cuts]:
        utterance.wait(5)
    onsets = sorted(float(u.onset_s or 0.0) for u in said + [c for c, _ in cuts])
    spoken_at = [float(d["t"]) for d in rt.lines if d.get("event") == "say"]
    latencies: list[float] = []
    for utterance in said:
        end = float(utterance.end_s or 0.0)
        nxt = next((o for o in onsets if o > end), float("inf"))
        reply = next((t for t in spoken_at if end < t < nxt), None)
        if reply is None:  # the robot did not answer this one aloud (the delivery went on)
            continue
        start = next((s for s, _ in sounds if s >= reply - 0.01), None)
        if start is not None and start < nxt:
            latencies.append(start - end)
    reactions: list[float] = []
    for utterance, asked in cuts:
        onset = float(utterance.onset_s or 0.0)
        playing = [(s, e) for s, e in sounds if asked <= s < onset]
        if playing and playing[-1][1] > onset - 0.05:
            reactions.append(playing[-1][1] - onset)
        else:
            notes.append("a barge-in found the robot already silent")
    return latencies, reactions, notes


def _line(name: str, xs: list[float], target: float) -> str:
    a = np.asarray(xs)
    p95 = float(np.percentile(a, 95))
    verdict = "met" if p95 < target else "NOT met"
    return (f"{name:<34} n={len(a):3d}  median {np.median(a):.3f} s  p95 {p95:.3f} s  "
            f"max {a.max():.3f} s  (target p95 < {target} s: {verdict})")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--turns", type=int, default=24, help="answers to time (at least)")
    ap.add_argument("--barge-ins", type=int, default=12, help="barge-ins to time (at least)")
    ap.add_argument("--barge-every", type=int, default=2,
                    help="cut off every N-th question (default: 2)")
    args = ap.parse_args()
    if not HAVE_PULSEAUDIO:
        print(f"bench_mic: {SKIP_REASON}", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp, Room(Path(tmp) / "room") as room:
        latencies, reactions, notes = asyncio.run(
            session(room, args.turns, args.barge_ins, args.barge_every, Path(tmp) / "state"))
    print(_line("reply (end of speech -> robot)", latencies, 0.8))
    print(_line("barge-in (onset -> robot silent)", reactions, 0.3))
    for note in notes:
        print(f"note: {note}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

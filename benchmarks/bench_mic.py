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
   question in the recording (target: p95 < 0.3 s);
3. in rooms with echo (`--echo 0.25,0.6`: the loudspeaker leaking back into the microphone at
   that amplitude, 60 ms late, reverberated, over room noise), each level without and with the
   sound server's echo canceller (`krr-assistant devices --echo-cancel`), side by side: the two
   figures above, the self-speech heard (utterances the robot reported hearing that the person
   never said), the robot's sentences it cut off itself (no barge-in), the utterances its echo
   gate dropped as its own words, and the canceller's echo return loss enhancement (ERLE: the
   echo's power in the raw microphone over its power in the cancelled one, while the robot
   alone speaks).

    .venv/bin/python -m benchmarks.bench_mic [--turns 24] [--barge-ins 12] [--echo 0.25,0.6]
"""

from __future__ import annotations

import argparse
import asyncio
import os
import re
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from speech import pulse_echo_cancel
from tests.fixtures.net import free_port
from tests.fixtures.person import TypedPerson
from tests.fixtures.room import HAVE_PULSEAUDIO, RATE, SKIP_REASON, Acoustics, Room, Said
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


FILLER = {"a", "the", "to", "for", "in", "of", "please", "office", "room"}


def _words(text: str) -> set[str]:
    return set(re.findall(r"[a-z0-9']+", text.lower())) - FILLER


@dataclass
class Figures:
    """One room's figures."""

    latencies: list[float] = field(default_factory=list)
    reactions: list[float] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    heard: int = 0
    """Utterances the robot reported hearing."""
    strangers: list[str] = field(default_factory=list)
    """Heard texts the person never said."""
    self_cuts: int = 0
    """Sentences cut off with no barge-in."""
    dropped: int = 0
    """Utterances the echo gate dropped as the robot's own words."""
    erle_db: float | None = None


async def session(room: Room, turns: int, barge_ins: int, barge_every: int,
                  state: Path) -> Figures:
    """Run deliveries until enough turns and barge-ins were measured."""
    texts: list[str] = []  # everything the person said
    said: list[Said] = []  # utterances said into silence (their replies are timed)
    cuts: list[tuple[Said, float]] = []  # (barging utterance, when its question was printed)
    notes: list[str] = []
    port = free_port()
    async with await open_hub(port):
        rt = RuntimeProcess(["--mic", "--sim", "grid", "--asr", "pocketsphinx", "--tts",
                             "pyttsx3", "--no-learn", "--echo-gate"], port, state, env=room.env)
        await rt.start(stdin=True)
        ready = await rt.wait_event(lambda d: d.get("event") == "info"
                                    and str(d.get("text", "")).startswith("ready"), timeout=300)
        k = questions = says = voices = 0
        person = TypedPerson(TRUTHS[0])
        texts.append(_opening(k, person.truth))
        said.append(room.say(texts[-1]))
        pending: tuple[str, str] | None = None  # (answer, question) said once it was heard
        barge: tuple[str, float, int] | None = None  # (answer, question's t, says before it)
        tasks: list[asyncio.Task[None]] = []

        async def cut_in(answer: str, asked: float, after: float) -> None:
            # the question itself is playing now (every earlier sentence has ended)
            await asyncio.to_thread(room.wait_sound, after)
            texts.append(answer)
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
                texts.append(_opening(k, person.truth))
                said.append(room.say(texts[-1]))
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
                    texts.append(pending[0])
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
    figures = Figures(latencies, reactions, notes)
    person_words = set().union(*(_words(t) for t in texts))
    heard = [str(d["text"]) for d in rt.lines if d.get("event") == "spoken" and d.get("text")]
    figures.heard = len(heard)
    figures.strangers = [h for h in heard if not _words(h) <= person_words]
    figures.self_cuts = max(0, sum(1 for d in rt.lines if d.get("event") == "voice"
                                   and d.get("cut") and not d.get("dropped")) - len(cuts))
    figures.dropped = sum(1 for d in rt.lines if d.get("event") == "echo")
    return figures


def erle_db(room: Room) -> float:
    """The canceller's ERLE in `room` (loaded): the robot alone says a long prompt twice,
    recorded from the raw microphone, then again from the cancelled one."""
    env = {**os.environ, **room.env}
    wav = room.speaker.wav("Which room should I deliver it to? Room one, room two or room "
                           "three? Here is a coke for Bob in room two. Is that right?")
    powers = []
    for source in ("person_mouth", pulse_echo_cancel.SOURCE):
        raw = room.folder / f"erle_{source}.raw"
        with raw.open("wb") as out:  # a file: a full pipe would stall the recording
            rec = subprocess.Popen(["parec", "-d", source, "--raw", "--format=s16le",
                                    f"--rate={RATE}", "--channels=1", "--latency-msec=10"],
                                   env=env, stdout=out, stderr=subprocess.DEVNULL)
            time.sleep(0.3)
            for _ in range(2):
                subprocess.run(["paplay", "-d", pulse_echo_cancel.SINK, str(wav)], env=env,
                               check=True, timeout=60)
            rec.terminate()
            rec.wait(10)
        x = np.fromfile(raw, np.int16).astype(np.float64)
        x = x[int(1.3 * RATE):]  # the first second: the canceller converging
        powers.append(float(np.mean(x * x)) + 1e-9 if x.size else float("nan"))
    return float(10 * np.log10(powers[0] / powers[1]))


def measure(acoustics: Acoustics, cancel: bool, args: argparse.Namespace) -> Figures:
    """One room's figures (its own daemon and runtime)."""
    with tempfile.TemporaryDirectory() as tmp, Room(Path(tmp) / "room", acoustics) as room:
        erle = None
        if cancel:
            ec = pulse_echo_cancel.enable(env={**os.environ, **room.env})
            if not ec.on:
                raise SystemExit(f"bench_mic: {ec.error}")
            erle = erle_db(room)
        figures = asyncio.run(session(room, args.turns, args.barge_ins, args.barge_every,
                                      Path(tmp) / "state"))
        figures.erle_db = erle
        return figures


def _p95(xs: list[float]) -> str:
    return f"{np.percentile(xs, 95):.3f} s" if xs else "-"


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
    ap.add_argument("--echo", default="",
                    help="echo levels to measure too, e.g. 0.25,0.6 (default: the dry room only)")
    ap.add_argument("--no-dry", action="store_true", help="skip the dry room")
    args = ap.parse_args()
    if not HAVE_PULSEAUDIO:
        print(f"bench_mic: {SKIP_REASON}", file=sys.stderr)
        return 2
    if not args.no_dry:
        dry = measure(Acoustics(), False, args)
        print(_line("reply (end of speech -> robot)", dry.latencies, 0.8))
        print(_line("barge-in (onset -> robot silent)", dry.reactions, 0.3))
        for note in dry.notes:
            print(f"note: {note}")
    levels = [float(x) for x in args.echo.split(",") if x.strip()]
    if not levels:
        return 0
    print(f"{'room':<28} {'canceller':<9} {'ERLE':>7} {'barge-in p95':>13} {'turn p95':>9} "
          f"{'never said':>10} {'self cut':>8} {'dropped':>7} {'n turns/barge':>13}")
    for leak in levels:
        acoustics = Acoustics(leak=leak, reverb=True, noise=60.0)
        for cancel in (False, True):
            f = measure(acoustics, cancel, args)
            erle = "-" if f.erle_db is None else f"{f.erle_db:.1f} dB"
            print(f"{'echo ' + format(leak, '.0%') + ', 60 ms, reverb':<28} "
                  f"{'on' if cancel else 'off':<9} {erle:>7} {_p95(f.reactions):>13} "
                  f"{_p95(f.latencies):>9} {len(f.strangers):>10} {f.self_cuts:>8} "
                  f"{f.dropped:>7} {len(f.latencies):>6}/{len(f.reactions):<6}", flush=True)
            for s in f.strangers:
                print(f"  heard, never said: {s!r}")
            for note in f.notes:
                print(f"  note: {note}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

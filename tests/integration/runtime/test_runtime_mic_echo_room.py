"""`krr-assistant run --mic` in a room where the robot hears itself (`tests.fixtures.room`
with `Acoustics`): its loudspeaker leaks back into the microphone at 25 % and 60 %, 60 ms
late, reverberated, over room noise, and in a talkative room another voice goes on behind.

The robot must serve the person's request on the person's own answers: every utterance it
reports hearing is one the person said, never its own prompt coming back.
"""

from __future__ import annotations

import asyncio
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from runtime_harness import Line, RuntimeProcess, is_question, watched_bus

from tests.fixtures.audio import HAVE_ESPEAK
from tests.fixtures.person import TypedPerson
from tests.fixtures.room import (
    ECHO_25,
    ECHO_60,
    HAVE_PULSEAUDIO,
    SKIP_REASON,
    TALKATIVE,
    Acoustics,
    Room,
)

# slow: five real-time deliveries whose echo judgement is still sensitive to load (one of the
# five failed in a full run on the loaded 2-core machine); `make test-all` runs them.
pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(not HAVE_PULSEAUDIO, reason=SKIP_REASON),
              pytest.mark.skipif(not HAVE_ESPEAK, reason="needs espeak-ng"),
              pytest.mark.timeout(600)]

TRUTH = ("coke", "room2", "bob")
MIC = ["--mic", "--sim", "grid", "--asr", "pocketsphinx", "--tts", "pyttsx3", "--no-learn",
       "--echo-gate"]
FILLER = {"a", "the", "to", "for", "in", "of", "please", "office", "room"}
"""Words a recogniser may put in or take out of anyone's sentence."""


def _words(text: str) -> set[str]:
    return set(re.findall(r"[a-z0-9']+", text.lower())) - FILLER


def _ready(doc: Line) -> bool:
    return doc.get("event") == "info" and str(doc.get("text", "")).startswith("ready")


async def _answer_aloud(rt: RuntimeProcess, room: Room, person: TypedPerson,
                        said: list[str]) -> None:
    """Answer each question once the robot has finished saying it (never barging in)."""
    question: str | None = None
    async for _, doc in rt.follow():
        if is_question(doc):
            question = str(doc["text"])
        elif doc.get("event") == "voice" and question is not None \
                and doc.get("text") == question:
            said.append(person.reply(question))
            room.say(said[-1])
            question = None


def echo_cancel(room: Room) -> str:
    """`krr-assistant devices --echo-cancel` in `room`: its one line."""
    out = subprocess.run([sys.executable, "-m", "assistant.cli", "devices", "--echo-cancel"],
                         env={**os.environ, **room.env}, capture_output=True, text=True,
                         timeout=60, check=True)
    return out.stdout.splitlines()[0]


def _delivery_in(tmp_path: Path, acoustics: Acoustics, cancel: bool = False
                 ) -> tuple[RuntimeProcess, list[str]]:
    person = TypedPerson(TRUTH)
    said = [person.request()]

    async def main() -> RuntimeProcess:
        with Room(tmp_path / "room", acoustics) as room:
            if cancel:
                assert echo_cancel(room).startswith("echo cancellation on"), room.log
            async with watched_bus() as (port, _got, _hub):
                rt = RuntimeProcess(MIC, port, tmp_path / "state", env=room.env)
                await rt.start(stdin=True)
                await rt.wait_event(_ready, timeout=240)
                room.say(said[0])
                answers = asyncio.create_task(_answer_aloud(rt, room, person, said))
                await rt.wait_event(lambda d: d.get("event") == "outcome", timeout=300)
                answers.cancel()
                await rt.close_stdin()
                rt.interrupt()
                await rt.wait(timeout=60)
        return rt

    return asyncio.run(main()), said


@pytest.mark.parametrize(("acoustics", "cancel"), [
    (ECHO_25, False), (ECHO_60, False), (TALKATIVE, False), (ECHO_25, True), (ECHO_60, True)],
    ids=["echo25", "echo60", "talkative", "echo25-cancelled", "echo60-cancelled"])
def test_the_robot_serves_the_person_and_never_hears_itself(
        tmp_path: Path, acoustics: Acoustics, cancel: bool) -> None:
    rt, said = _delivery_in(tmp_path, acoustics, cancel)
    assert "Traceback" not in rt.stderr.decode(), rt.stderr.decode()[-2000:]
    person_words = set().union(*(_words(s) for s in said))
    heard = [str(d["text"]) for d in rt.lines if d.get("event") == "spoken" and d.get("text")]
    assert heard, "nothing was heard"
    strangers = [h for h in heard if not _words(h) <= person_words]
    itself = []  # heard texts made of what the robot had said before they were heard
    robot_words: set[str] = set()
    for d in rt.lines:
        if d.get("event") == "say":
            robot_words |= _words(str(d["text"]))
        elif d.get("event") == "spoken" and d.get("text") in strangers \
                and _words(str(d["text"])) <= robot_words:
            itself.append(str(d["text"]))
    assert not itself, f"the robot heard itself: {itself} (the person said: {said})"
    if not acoustics.background:  # a voice behind the person may add its words to theirs
        assert not strangers, f"heard what the person never said: {strangers} ({said})"
    cut = [d["text"] for d in rt.lines if d.get("event") == "voice" and d.get("cut")]
    assert not cut, f"the robot cut itself off (its echo taken for a barge-in): {cut}"
    outcome = next(d for d in rt.lines if d.get("event") == "outcome")
    assert outcome["state"] == "done" and outcome["fulfilled"], outcome
    assert tuple(outcome["served"]) == TRUTH

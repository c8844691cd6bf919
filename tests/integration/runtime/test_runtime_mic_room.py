"""`krr-assistant run --mic` in a virtual room (`tests.fixtures.room`): a private PulseAudio
daemon whose pipe source is the person's mouth and whose null sink is the robot's loudspeaker.

Everything is real: PortAudio through ALSA's PulseAudio plugin, espeak-ng speech fed in real
time, pocketsphinx listening, pyttsx3 speaking, zenoh on loopback, the grid simulator. The
barge-in figure is read off the loudspeaker's recording against the feed's stamps.
"""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest
from runtime_harness import Line, RuntimeProcess, is_question, watched_bus

from tests.fixtures.audio import HAVE_ESPEAK
from tests.fixtures.person import TypedPerson
from tests.fixtures.room import HAVE_PULSEAUDIO, SKIP_REASON, Room

pytestmark = [pytest.mark.skipif(not HAVE_PULSEAUDIO, reason=SKIP_REASON),
              pytest.mark.skipif(not HAVE_ESPEAK, reason="needs espeak-ng")]

TRUTH = ("coke", "room2", "bob")
MIC = ["--mic", "--sim", "grid", "--asr", "pocketsphinx"]


def _ready(doc: Line) -> bool:
    return doc.get("event") == "info" and str(doc.get("text", "")).startswith("ready")


def _outcome(doc: Line) -> bool:
    return doc.get("event") == "outcome"


async def _speak_answers(rt: RuntimeProcess, room: Room, person: TypedPerson,
                         wait_for_voice: bool) -> None:
    """Answer every question aloud: after the robot finished saying it, or at once."""
    question: str | None = None
    async for _, doc in rt.follow():
        if is_question(doc):
            question = str(doc["text"])
            if not wait_for_voice:
                room.say(person.reply(question))
                question = None
        elif doc.get("event") == "voice" and doc.get("text") == question:
            room.say(person.reply(question))
            question = None


def _spoken_delivery(tmp_path: Path, argv: list[str], timeout: float) -> None:
    """A request spoken as soon as the runtime is ready, the robot's questions spoken into
    the loudspeaker, each answered aloud after it ended: the delivery of the true request."""
    person = TypedPerson(TRUTH)

    async def main() -> tuple[int, RuntimeProcess, Room]:
        with Room(tmp_path / "room") as room:
            async with watched_bus() as (port, _got, _hub):
                rt = RuntimeProcess([*argv, "--tts", "pyttsx3"], port, tmp_path / "state",
                                    env=room.env)
                await rt.start(stdin=True)
                await rt.wait_event(_ready, timeout=240)
                room.say(person.request())
                answers = asyncio.create_task(_speak_answers(rt, room, person, True))
                heard = await rt.wait_event(lambda d: d.get("event") == "spoken", timeout=60)
                assert heard["text"], f"the first request was not heard: {heard}"
                await rt.wait_event(_outcome, timeout=timeout)
                answers.cancel()
                await rt.close_stdin()
                rt.interrupt()
                rc = await rt.wait(timeout=60)
        return rc, rt, room

    rc, rt, room = asyncio.run(main())
    assert rc in (0, 130), rt.stderr.decode()[-2000:]
    spoken = [d for d in rt.lines if d.get("event") == "spoken"]
    # The slots are what must be heard; the recogniser may take the article for another.
    assert "coke for bob" in spoken[0]["text"], spoken[0]
    outcome = next(d for d in rt.lines if _outcome(d))
    assert outcome["state"] == "done" and outcome["fulfilled"], outcome
    assert tuple(outcome["served"]) == TRUTH
    voices = [d for d in rt.lines if d.get("event") == "voice"]
    assert voices and not any(v["cut"] for v in voices), [v for v in voices if v["cut"]]
    assert room.sounds(), "nothing reached the loudspeaker"
    assert "Traceback" not in rt.stderr.decode()


def test_a_request_spoken_at_ready_is_heard_and_delivered(tmp_path: Path) -> None:
    """With idle learning on: its sessions end (and wake the main loop) while the person
    speaks, which lost the first request before."""
    _spoken_delivery(tmp_path, MIC, timeout=240)


@pytest.mark.slow
@pytest.mark.sim
@pytest.mark.timeout(900)
def test_a_spoken_delivery_in_the_pybullet_office(tmp_path: Path) -> None:
    _spoken_delivery(tmp_path, ["--mic", "--asr", "pocketsphinx", "--no-learn"], timeout=600)


def test_barge_in_stops_the_robot_within_0_3_s(tmp_path: Path) -> None:
    """The person answers while the robot is still asking: the loudspeaker's recording goes
    quiet within 0.3 s of the person's speech onset."""
    person = TypedPerson(TRUTH)

    async def main() -> tuple[list[float], RuntimeProcess]:
        gaps: list[float] = []
        with Room(tmp_path / "room") as room:
            async with watched_bus() as (port, _got, _hub):
                rt = RuntimeProcess([*MIC, "--tts", "pyttsx3", "--no-learn"], port,
                                    tmp_path / "state", env=room.env)
                await rt.start(stdin=True)
                await rt.wait_event(_ready, timeout=240)
                room.say("a coke for bob")  # no room: the robot asks, at length
                asked = await rt.wait_event(is_question, timeout=60)
                # Answer as soon as the question is heard from the loudspeaker.
                await asyncio.to_thread(room.wait_sound, asked["t"])
                said = room.say(person.reply(str(asked["text"])))
                await asyncio.to_thread(said.wait)
                cut = await rt.wait_event(lambda d: d.get("event") == "voice", timeout=30)
                await asyncio.sleep(0.5)  # the recording catches up
                assert said.onset_s is not None
                playing = [(s, e) for s, e in room.sounds() if s < said.onset_s]
                assert playing and playing[-1][0] >= asked["t"], "the question never played"
                gaps.append(playing[-1][1] - said.onset_s)
                assert cut["cut"], cut
                rt.interrupt()
                await rt.wait(timeout=60)
        return gaps, rt

    gaps, rt = asyncio.run(main())
    assert gaps[0] < 0.3, f"the robot went on {gaps[0]:.3f} s after the person began"
    assert "Traceback" not in rt.stderr.decode()


def test_silence_is_an_unknown_answer(tmp_path: Path) -> None:
    async def main() -> RuntimeProcess:
        with Room(tmp_path / "room") as room:
            async with watched_bus() as (port, _got, _hub):
                rt = RuntimeProcess([*MIC, "--no-learn"], port, tmp_path / "state",
                                    env=room.env)
                await rt.start(stdin=True)
                await rt.wait_event(_ready, timeout=240)
                room.say("a coke for bob")  # no room: the robot asks
                await rt.wait_event(is_question, timeout=60)
                # Nobody answers: the listen gives up after its wait, UNKNOWN.
                await rt.wait_event(lambda d: d.get("event") == "heard"
                                    and d.get("observation") == "unknown", timeout=60)
                rt.interrupt()
                await rt.wait(timeout=60)
        return rt

    rt = asyncio.run(main())
    spoken = [d for d in rt.lines if d.get("event") == "spoken"]
    assert spoken[-1]["text"] == ""


def test_sound_server_killed_mid_dialog_falls_back_to_typed_input(tmp_path: Path) -> None:
    person = TypedPerson(TRUTH)

    async def main() -> tuple[int, RuntimeProcess]:
        with Room(tmp_path / "room") as room:
            async with watched_bus() as (port, _got, _hub):
                rt = RuntimeProcess([*MIC, "--tts", "pyttsx3", "--no-learn"], port,
                                    tmp_path / "state", env=room.env)
                await rt.start(stdin=True)
                await rt.wait_event(_ready, timeout=240)
                room.say("a coke for bob")  # no room: the robot asks
                question = await rt.wait_event(is_question, timeout=60)
                room.kill()
                await rt.wait_event(lambda d: d.get("event") == "warning"
                                    and "typed input" in str(d.get("text")), timeout=30)
                await rt.send(person.reply(str(question["text"])))
                typed = asyncio.create_task(_type_answers(rt, person))
                await rt.wait_event(_outcome, timeout=120)
                typed.cancel()
                await rt.close_stdin()
                rc = await rt.wait(timeout=60)
        return rc, rt

    rc, rt = asyncio.run(main())
    err = rt.stderr.decode()
    assert rc == 0, err[-2000:]
    assert "Traceback" not in err
    warnings = [str(d["text"]) for d in rt.lines if d.get("event") == "warning"]
    assert sum("typed input" in w for w in warnings) == 1, warnings
    assert sum("text only" in w for w in warnings) <= 1, warnings
    outcome = next(d for d in rt.lines if _outcome(d))
    assert outcome["state"] == "done", outcome


async def _type_answers(rt: RuntimeProcess, person: TypedPerson) -> None:
    async for _, doc in rt.follow(len(rt.lines)):
        if is_question(doc):
            await rt.send(person.reply(str(doc["text"])))

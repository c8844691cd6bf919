"""A spoken "no" to "Here is ... Is that right?" sends the robot back to ask again, as a typed
one does: real dialog code, espeak-ng speech cut into 30 ms microphone blocks, heard by real
pocketsphinx through the runtime's live listener, judged on the shipped calibration's channel."""

from __future__ import annotations

import asyncio
import io
import json
from pathlib import Path

import numpy as np
import pytest

from assistant.delivery.confirmation import Verdict
from assistant.dialog.calibrated import params_from
from assistant.dialog.policy import compute_policy
from assistant.dialog.pomdp import TYPED, ObservationParams, build_model
from assistant.runtime.console import Console
from assistant.runtime.listeners import LiveListener
from assistant.runtime.publish import RuntimePublisher
from assistant.runtime.session import DeliverySession, SessionOutcome
from bus.keys import Keys
from bus.memory import MemoryHub, MemoryTransport
from bus.messages import NavResult, NavStatus, TaskEvent, TaskState
from speech.backends import make_recognizer
from speech.calibration import shipped
from speech.protocols import Expectation, PromptKind, Recognition, Recognizer, Vocabulary
from speech.text_recognizer import TextRecognizer
from tests.fixtures.audio import HAVE_ESPEAK, Speaker
from tests.fixtures.person import TypedPerson

pytestmark = pytest.mark.skipif(not HAVE_ESPEAK, reason="needs espeak-ng")

VOCAB = Vocabulary(("coke", "coffee"), ("room1", "room2"), ("bob",))
TRUTH = ("coke", "room2", "bob")
S = TaskState


class Arrives:
    """Legs that always arrive (the confirmation is under test, not the driving)."""

    async def navigate(self, task_id, goal, stamp=0.0, factors=None, timeout_s=600.0,  # type: ignore[no-untyped-def]
                       progress=None):
        return NavResult(stamp=0.0, task_id=task_id, success=True, steps=10, cost=10.0,
                         status=NavStatus.SUCCEEDED)

    async def resume(self, timeout_s=None):  # type: ignore[no-untyped-def]
        return True


class Person:
    """Types truthful dialog answers; answers each "Is that right?" from `confirmations`,
    typed, or spoken into a microphone (`speaker` set) and heard by `recognizer`."""

    def __init__(self, confirmations: list[str], speaker: Speaker | None = None,
                 recognizer: Recognizer | None = None, snr_db: float | None = None) -> None:
        self.typed = TypedPerson(TRUTH, VOCAB)
        self.text = TextRecognizer(VOCAB)
        self.confirmations = confirmations
        self.speaker = speaker
        self.recognizer = recognizer
        self.snr_db = snr_db
        self.heard: list[Recognition] = []

    async def listen(self, expect: Expectation) -> Recognition | None:
        return self.text.recognize(self.typed.answer(expect), expect)

    async def confirm(self, served: tuple[str, str, str]) -> Recognition | None:
        expect = Expectation(PromptKind.CONFIRM, slot="item", value=served[0])
        words = self.confirmations.pop(0)
        if self.speaker is None or self.recognizer is None:
            rec = self.text.recognize(words, expect)
        else:
            audio = self.speaker.audio(words, snr_db=self.snr_db)
            pcm = np.concatenate([np.zeros(8000, np.int16), audio.samples,
                                  np.zeros(16000, np.int16)])
            blocks = [pcm[i:i + 480] for i in range(0, len(pcm), 480)]
            mic = LiveListener(blocks, self.recognizer, Console(True, out=io.StringIO()))
            got = await mic.confirm(served)
            assert got is not None
            rec = got
        self.heard.append(rec)
        return rec


@pytest.fixture(scope="module")
def policy():  # type: ignore[no-untyped-def]
    reqs = [(i, r, "bob") for i in VOCAB.items for r in VOCAB.rooms]
    td = np.full((4, 4), 0.5)
    np.fill_diagonal(td, 0.9)
    model = build_model(reqs, np.ones(4), td, vocabulary=VOCAB)
    return compute_policy(model, np.random.default_rng(0), n_points=60, refine_points=60)


@pytest.fixture(scope="module")
def recognizer() -> Recognizer:
    return make_recognizer("pocketsphinx", VOCAB)


@pytest.fixture(scope="module")
def speech_channel() -> ObservationParams:
    calibration = shipped("pocketsphinx")
    assert calibration is not None
    return params_from(calibration)


async def _deliver(policy, person: Person, channel: ObservationParams  # type: ignore[no-untyped-def]
                   ) -> tuple[SessionOutcome, list[TaskState], list[str], str]:
    async with MemoryTransport(MemoryHub()) as bus:
        keys = Keys()
        sub = bus.subscribe(keys.task, expected=TaskEvent)
        said: list[str] = []

        async def say(text: str) -> None:
            said.append(text)

        out = io.StringIO()
        opening = person.text.recognize(person.typed.request(), Expectation(PromptKind.REQUEST))
        session = DeliverySession("d1", policy, person, Arrives(),
                                  RuntimePublisher(bus, keys, lambda: 0.0),
                                  Console(True, out=out), say, channel=channel)
        outcome = await asyncio.wait_for(session.run(opening), 120)
        states: list[TaskState] = []
        while True:
            try:
                _, ev = await sub.recv(timeout=0.1)
            except TimeoutError:
                break
            states.append(ev.state)
        return outcome, states, said, out.getvalue()


def _verdicts(console: str) -> list[str]:
    lines = [json.loads(line) for line in console.splitlines()]
    return [d["verdict"] for d in lines if d.get("event") == "confirmation"]


@pytest.mark.parametrize(("no", "snr_db"), [
    ("no", None), ("nope", None), ("no", 10.0), ("no it is not", None), ("no a coffee", None)])
def test_a_spoken_no_at_the_final_confirmation_goes_back_and_asks_again_as_a_typed_one(
        policy, recognizer, speech_channel, tmp_path: Path, no: str,  # type: ignore[no-untyped-def]
        snr_db: float | None) -> None:
    typed = Person([no, "yes"])
    spoken = Person([no, "yes"], Speaker(tmp_path / "clips"), recognizer, snr_db)
    t_outcome, t_states, t_said, t_console = asyncio.run(_deliver(policy, typed, TYPED))
    s_outcome, s_states, s_said, s_console = asyncio.run(_deliver(policy, spoken,
                                                                  speech_channel))
    first = spoken.heard[0]
    assert first.backend == "pocketsphinx" and first.text.split()[0] in ("no", "nope"), first
    back = [S.DIALOG, S.SERVING, S.NAVIGATING, S.CONFIRMING, S.RETURNING, S.DIALOG]
    assert t_states[:6] == back
    assert s_states == t_states
    assert s_said == t_said
    assert "Sorry about that. I will go back to the shop and ask again." in s_said
    assert _verdicts(s_console) == _verdicts(t_console) == [Verdict.WRONG.value,
                                                            Verdict.RIGHT.value]
    assert s_outcome.dialogs == t_outcome.dialogs == 2
    assert s_outcome.fulfilled and t_outcome.fulfilled

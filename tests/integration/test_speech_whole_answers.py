"""A whole request said in answer to a general question updates every slot it names.

Real parts: the knowledge base (plingo), the runtime's policy on the shipped pocketsphinx
calibration (flat and scaled), its delivery session and recorded-audio listener, and real
pocketsphinx on espeak-ng recordings synthesised at test time. The person's opening is
unrelated speech (heard as nothing), and the first general question is answered with the whole
request, as a new user does.
"""

from __future__ import annotations

import asyncio
import io
from pathlib import Path

import numpy as np
import pytest

from assistant.runtime.console import Console
from assistant.runtime.listeners import RecordingListener
from assistant.runtime.publish import RuntimePublisher
from assistant.runtime.session import DeliverySession
from assistant.runtime.wiring import runtime_policy, speech_channel
from assistant.settings import DialogKind
from bus.keys import Keys
from bus.memory import MemoryHub, MemoryTransport
from reasoning.kb import KnowledgeBase
from sim_world.office_map import default_map_path, load_map
from speech.frontend import AudioFrontend
from speech.protocols import SLOTS, Expectation, PromptKind, Recognition
from speech.recordings import RecordingSet, synthesise_recordings
from tests.fixtures.audio import HAVE_ESPEAK

pytestmark = pytest.mark.skipif(not HAVE_ESPEAK, reason="espeak-ng not installed")

TRUTH = ("coffee", "room4", "john")
"""Room four has no owner and john's office is room one: the prior names none of it."""


class WholeAnswers(RecordingListener):
    """The recorded person, answering the first general question with the whole request."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        self.asked: list[Expectation] = []
        self.heard: list[Recognition] = []

    async def listen(self, expect: Expectation) -> Recognition | None:
        self.asked.append(expect)
        first_ask = expect.kind is PromptKind.ASK_SLOT and all(
            e.kind is not PromptKind.ASK_SLOT for e in self.asked[:-1])
        if first_ask:
            rec = await self._hear(self.recordings.request(self._truth_map()), expect)
        else:
            rec = await super().listen(expect)
        self.heard.append(rec)
        return rec


@pytest.fixture(scope="module")
def world(tmp_path_factory: pytest.TempPathFactory) -> tuple[KnowledgeBase, object, Path]:
    office = load_map(default_map_path())
    kb = KnowledgeBase.load(office, [], tmp_path_factory.mktemp("state"))
    folder = tmp_path_factory.mktemp("recordings")
    synthesise_recordings(folder, kb.vocabulary, requests=[TRUTH])
    return kb, office, folder


async def _dialog(kb: KnowledgeBase, office: object, folder: Path, dialog: DialogKind
                  ) -> tuple[WholeAnswers, list[dict[str, object]]]:
    from speech.pocketsphinx_backend import PocketsphinxRecognizer

    params, _ = speech_channel(None, "pocketsphinx", kb.vocabulary)
    policy = runtime_policy(kb, office, params, 0, dialog=dialog)  # type: ignore[arg-type]
    out = io.StringIO()
    console = Console(True, out=out)
    frontend = AudioFrontend(PocketsphinxRecognizer(kb.vocabulary))
    person = WholeAnswers(RecordingSet.load(folder, kb.vocabulary), frontend, console,
                          np.random.default_rng(0))
    person.truth = TRUTH
    async with MemoryTransport(MemoryHub()) as bus:
        pub = RuntimePublisher(bus, Keys(), lambda: 0.0)

        async def say(text: str) -> None:
            return None

        session = DeliverySession("d1", policy, person, None, pub,  # type: ignore[arg-type]
                                  console, say)
        opening = await person._hear(RecordingSet.load(folder, kb.vocabulary).oov(),
                                     Expectation(PromptKind.REQUEST))
        action = await asyncio.wait_for(session.dialog(opening), 120)
    assert action is not None and action.request == TRUTH
    import json

    events = [json.loads(line) for line in out.getvalue().splitlines()]
    return person, [e for e in events if e.get("event") == "heard"]


@pytest.mark.parametrize("dialog", [DialogKind.FLAT, DialogKind.SCALED])
def test_a_whole_spoken_request_answers_a_general_question(
        world: tuple[KnowledgeBase, object, Path], dialog: DialogKind) -> None:
    kb, office, folder = world
    person, heard = asyncio.run(_dialog(kb, office, folder, dialog))
    assert heard[0]["observation"] == "unknown"  # the unrelated opening
    ask = next(i for i, e in enumerate(person.asked) if e.kind is PromptKind.ASK_SLOT)
    turn = heard[ask + 1]  # the opening is the first heard turn
    assert turn["slots"] == dict(zip(SLOTS, TRUTH, strict=True))
    marginals = turn["belief"]["marginals"]  # type: ignore[index]
    for slot, value in zip(SLOTS, TRUTH, strict=True):
        best = max(marginals[slot].items(), key=lambda kv: kv[1])
        assert best[0] == value and best[1] > 0.9, (slot, marginals[slot])

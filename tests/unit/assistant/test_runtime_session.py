"""Unit tests of the runtime's delivery session and console, with fakes around real dialog code."""

from __future__ import annotations

import asyncio
import io

import numpy as np
import pytest

from assistant.dialog.policy import compute_policy
from assistant.dialog.pomdp import build_model
from assistant.runtime.console import Console, LineSource
from assistant.runtime.navigation import LegResult
from assistant.runtime.publish import RuntimePublisher
from assistant.runtime.session import DeliverySession
from assistant.runtime.settings import parse_truth
from bus.errors import BadInputError
from bus.keys import Keys
from bus.memory import MemoryHub, MemoryTransport
from bus.messages import NavStatus, TaskEvent
from speech.protocols import Expectation, PromptKind, Vocabulary
from speech.text_frontend import TextRecognizer
from tests.fixtures.person import TypedPerson

VOCAB = Vocabulary(("coke", "coffee"), ("room1", "room2"), ("bob",))
REQS = [(i, r, "bob") for i in VOCAB.items for r in VOCAB.rooms]


TRUTH = {"item": "coke", "room": "room2", "person": "bob"}


class Typed:
    """A person typing truthful answers (`tests.fixtures.person`) through the real recogniser."""

    def __init__(self, answers: int) -> None:
        self.answers = answers
        self.person = TypedPerson((TRUTH["item"], TRUTH["room"], TRUTH["person"]), VOCAB)
        self.rec = TextRecognizer(VOCAB)

    async def listen(self, expect: Expectation):  # type: ignore[no-untyped-def]
        if self.answers <= 0:
            return None
        self.answers -= 1
        return self.rec.recognize(self.person.answer(expect), expect)

    async def confirm(self, served):  # type: ignore[no-untyped-def]
        return self.rec.recognize(self.person.confirms(served),
                                  Expectation(PromptKind.CONFIRM, "item", served[0]))


class Legs:
    """Fake legs: the first `fail_first` calls are interrupted, then every leg arrives."""

    def __init__(self, interrupted: int = 0) -> None:
        self.interrupted = interrupted
        self.goals: list[str] = []
        self.resumed = 0

    async def navigate(self, task_id, goal, stamp=0.0, factors=None, timeout_s=600.0):  # type: ignore[no-untyped-def]
        self.goals.append(goal)
        if self.interrupted:
            self.interrupted -= 1
            return LegResult(goal, False, 3, 3.0, NavStatus.INTERRUPTED, "simulator stopped")
        return LegResult(goal, True, 10, 10.0, NavStatus.SUCCEEDED)

    async def resume(self, timeout_s=None):  # type: ignore[no-untyped-def]
        self.resumed += 1
        return True


@pytest.fixture(scope="module")
def policy():  # type: ignore[no-untyped-def]
    td = np.full((4, 4), 0.5)
    np.fill_diagonal(td, 0.9)
    model = build_model(REQS, np.ones(4), td, vocabulary=VOCAB)
    return compute_policy(model, np.random.default_rng(0), n_points=60, refine_points=60)


async def _run(policy, legs, answers):  # type: ignore[no-untyped-def]
    async with MemoryTransport(MemoryHub()) as bus:
        keys = Keys()
        sub = bus.subscribe(keys.task, expected=TaskEvent)
        pub = RuntimePublisher(bus, keys, lambda: 0.0)
        said: list[str] = []

        async def say(text: str) -> None:
            said.append(text)

        person = Typed(answers)
        opening = person.rec.recognize("a coke for bob to room two",
                                       Expectation(PromptKind.REQUEST))
        session = DeliverySession("d1", policy, person, legs, pub,
                                  Console(True, out=io.StringIO()), say)
        outcome = await asyncio.wait_for(session.run(opening), 30)
        states = []
        while True:
            try:
                _, ev = await sub.recv(timeout=0.1)
            except TimeoutError:
                break
            states.append(ev.state)
        return outcome, states, said


def test_a_delivery_serves_drives_and_returns(policy) -> None:  # type: ignore[no-untyped-def]
    legs = Legs()
    outcome, states, said = asyncio.run(_run(policy, legs, 20))
    assert outcome.fulfilled and outcome.served == ("coke", "room2", "bob")
    assert legs.goals == ["room2", "shop"]
    assert states[0] == "dialog" and states[-1] == "done"
    assert any("Is that right?" in s for s in said)


def test_an_interrupted_leg_is_driven_again_after_resume(policy) -> None:  # type: ignore[no-untyped-def]
    legs = Legs(interrupted=1)
    outcome, states, _ = asyncio.run(_run(policy, legs, 20))
    assert legs.resumed == 1 and legs.goals[:2] == ["room2", "room2"]
    assert "interrupted" in states and outcome.fulfilled


def test_input_ending_mid_dialog_cancels_cleanly(policy) -> None:  # type: ignore[no-untyped-def]
    legs = Legs()
    outcome, states, _ = asyncio.run(_run(policy, legs, 0))
    if outcome.state == "cancelled":
        assert states[-1] == "cancelled" and not legs.goals
    else:  # the policy served at once: nothing was asked, the delivery went ahead
        assert outcome.questions == 0


def test_truth_parsing_is_strict() -> None:
    assert parse_truth("item=coke,room=room2,person=bob") == ("coke", "room2", "bob")
    for bad in ("coke", "item=coke,room=room2", "item=coke,room=room2,colour=red"):
        with pytest.raises(BadInputError, match="--truth"):
            parse_truth(bad)


def test_line_source_reports_the_end_of_input_after_every_line_and_keeps_reporting_it() -> None:
    async def main() -> list[str | None]:
        src = LineSource(io.StringIO("a\nb\n"))
        src.start()
        return [await src.get(5), await src.get(5), await src.get(5), await src.get(5)]

    # the second None is what the main loop sees after a dialog consumed the first
    assert asyncio.run(main()) == ["a", "b", None, None]


def test_a_cancelled_delivery_reports_the_questions_it_asked(policy) -> None:  # type: ignore[no-untyped-def]
    cancelled = 0
    for answers in (1, 2):
        legs = Legs()
        outcome, _, said = asyncio.run(_run(policy, legs, answers))
        if outcome.state != "cancelled":  # the policy served before the input ended
            continue
        cancelled += 1
        asked = sum(s.endswith("?") for s in said)
        assert outcome.questions == asked == answers + 1  # the last one went unanswered
        assert outcome.qa_cost > 0 and outcome.questions_per_dialog == [outcome.questions]
    assert cancelled  # the case under test happened

"""Unit tests of the runtime's delivery session and console, with fakes around real dialog code."""

from __future__ import annotations

import asyncio
import io

import numpy as np
import pytest

from assistant.dialog.policy import compute_policy
from assistant.dialog.pomdp import build_model
from assistant.runtime.console import Console, LineSource
from assistant.runtime.publish import RuntimePublisher
from assistant.runtime.session import DeliverySession
from assistant.runtime.settings import parse_truth
from bus.errors import BadInputError
from bus.keys import Keys
from bus.memory import MemoryHub, MemoryTransport
from bus.messages import NavResult, NavStatus, Request, TaskEvent, TaskOutcome, TaskState
from speech.protocols import Expectation, PromptKind, Vocabulary
from speech.text_recognizer import TextRecognizer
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
    """Fake legs: the first `interrupted` are cut short, legs to `fail` fail, the rest arrive."""

    def __init__(self, interrupted: int = 0, fail: frozenset[str] = frozenset()) -> None:
        self.interrupted = interrupted
        self.fail = fail
        self.goals: list[str] = []
        self.resumed = 0

    async def navigate(self, task_id, goal, stamp=0.0, factors=None, timeout_s=600.0,  # type: ignore[no-untyped-def]
                       progress=None):
        self.goals.append(goal)
        if self.interrupted:
            self.interrupted -= 1
            return NavResult(stamp=0.0, task_id=task_id, success=False, steps=3, cost=3.0,
                             status=NavStatus.INTERRUPTED, message="simulator stopped")
        if goal in self.fail:
            return NavResult(stamp=0.0, task_id=task_id, success=False, steps=40, cost=40.0,
                             status=NavStatus.FAILED, message="trapped by walkers")
        return NavResult(stamp=0.0, task_id=task_id, success=True, steps=10, cost=10.0,
                         status=NavStatus.SUCCEEDED)

    async def resume(self, timeout_s=None):  # type: ignore[no-untyped-def]
        self.resumed += 1
        return True


class SaysNoFirst:
    """A typed person who says "no" to the first delivery and asks again in a whole sentence."""

    def __init__(self, answers: int) -> None:
        self.person = Typed(answers)
        self.rec = self.person.rec
        self.confirmations: list[Request] = []

    async def listen(self, expect: Expectation):  # type: ignore[no-untyped-def]
        if expect.kind is PromptKind.REQUEST:
            return self.rec.recognize("a coke for bob to room two", expect)
        return await self.person.listen(expect)

    async def confirm(self, served):  # type: ignore[no-untyped-def]
        self.confirmations.append(served)
        answer = "no" if len(self.confirmations) == 1 else "yes"
        return self.rec.recognize(answer, Expectation(PromptKind.CONFIRM, "item", served[0]))


@pytest.fixture(scope="module")
def policy():  # type: ignore[no-untyped-def]
    td = np.full((4, 4), 0.5)
    np.fill_diagonal(td, 0.9)
    model = build_model(REQS, np.ones(4), td, vocabulary=VOCAB)
    return compute_policy(model, np.random.default_rng(0), n_points=60, refine_points=60)


async def _run(policy, legs, answers, person=None):  # type: ignore[no-untyped-def]
    async with MemoryTransport(MemoryHub()) as bus:
        keys = Keys()
        sub = bus.subscribe(keys.task, expected=TaskEvent)
        pub = RuntimePublisher(bus, keys, lambda: 0.0)
        said: list[str] = []

        async def say(text: str) -> None:
            said.append(text)

        person = person or Typed(answers)
        opening = person.rec.recognize("a coke for bob to room two",
                                       Expectation(PromptKind.REQUEST))
        session = DeliverySession("d1", policy, person, legs, pub,
                                  Console(True, out=io.StringIO()), say)
        outcome = await asyncio.wait_for(session.run(opening), 30)
        events: list[TaskEvent] = []
        while True:
            try:
                _, ev = await sub.recv(timeout=0.1)
            except TimeoutError:
                break
            events.append(ev)
        return outcome, events, said


def _states(events: list[TaskEvent]) -> list[TaskState]:
    return [ev.state for ev in events]


def test_a_delivery_serves_drives_and_returns(policy) -> None:  # type: ignore[no-untyped-def]
    legs = Legs()
    outcome, events, said = asyncio.run(_run(policy, legs, 20))
    coke2 = Request("coke", "room2", "bob")
    assert outcome.fulfilled and outcome.served == coke2 and outcome.state is TaskState.DONE
    assert legs.goals == ["room2", "shop"]
    S = TaskState
    assert _states(events) == [S.DIALOG, S.SERVING, S.NAVIGATING, S.CONFIRMING, S.RETURNING,
                               S.DONE]
    assert [ev.progress for ev in events] == [0.0, 0.1, 0.3, 0.3, 0.9, 1.0]
    assert [ev.request for ev in events] == [None] + [coke2] * 5
    assert [ev.outcome for ev in events] == [None] * 5 + [TaskOutcome.FULFILLED]
    assert [ev.message for ev in events[2:5]] == ["driving to room2",
                                                  "asking whether the delivery is right",
                                                  "driving to shop"]
    assert any("Is that right?" in s for s in said)
    assert [r.cost for r in outcome.legs] == [10.0, 10.0]


def test_a_wrong_delivery_goes_back_asks_again_and_redelivers(policy) -> None:  # type: ignore[no-untyped-def]
    legs, person = Legs(), SaysNoFirst(40)
    outcome, events, said = asyncio.run(_run(policy, legs, 40, person))
    S = TaskState
    states = _states(events)
    assert states[:6] == [S.DIALOG, S.SERVING, S.NAVIGATING, S.CONFIRMING, S.RETURNING,
                          S.DIALOG]
    assert states[6:] == [S.SERVING, S.NAVIGATING, S.CONFIRMING, S.RETURNING, S.DONE]
    assert [ev.progress for ev in events if ev.state is S.RETURNING] == [0.5, 0.9]
    assert [ev.progress for ev in events if ev.state is S.NAVIGATING] == [0.3, 0.8]
    assert legs.goals == ["room2", "shop", "room2", "shop"]
    assert outcome.fulfilled and outcome.dialogs == 2 and len(person.confirmations) == 2
    assert len(outcome.questions_per_dialog) == 2
    assert "Sorry about that. I will go back to the shop and ask again." in said


def test_a_failed_leg_fails_the_delivery_and_the_robot_drives_home(policy) -> None:  # type: ignore[no-untyped-def]
    legs = Legs(fail=frozenset({"room2"}))
    outcome, events, said = asyncio.run(_run(policy, legs, 20))
    S = TaskState
    assert _states(events) == [S.DIALOG, S.SERVING, S.NAVIGATING, S.RETURNING, S.FAILED]
    assert legs.goals == ["room2", "shop"]
    last = events[-1]
    assert (last.outcome, last.progress, last.message) == (TaskOutcome.NOT_FULFILLED, 1.0,
                                                           "could not reach room2")
    assert not outcome.fulfilled and outcome.state is S.FAILED
    assert "Sorry, I could not get to room two." in said
    assert not any("Is that right?" in s for s in said)


def test_an_interrupted_leg_is_driven_again_after_resume(policy) -> None:  # type: ignore[no-untyped-def]
    legs = Legs(interrupted=1)
    outcome, events, _ = asyncio.run(_run(policy, legs, 20))
    assert legs.resumed == 1 and legs.goals[:2] == ["room2", "room2"]
    S = TaskState
    assert _states(events)[2:5] == [S.NAVIGATING, S.INTERRUPTED, S.NAVIGATING]
    assert events[3].message == "simulator stopped" and events[3].progress == 0.3
    assert outcome.fulfilled
    assert [r.status for r in outcome.legs] == [NavStatus.INTERRUPTED, NavStatus.SUCCEEDED,
                                                NavStatus.SUCCEEDED]


def test_input_ending_mid_dialog_cancels_cleanly(policy) -> None:  # type: ignore[no-untyped-def]
    legs = Legs()
    outcome, events, _ = asyncio.run(_run(policy, legs, 0))
    if outcome.state is TaskState.CANCELLED:
        assert _states(events) == [TaskState.DIALOG, TaskState.CANCELLED] and not legs.goals
        assert events[-1].outcome is None and events[-1].message == "input ended"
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
        if outcome.state is not TaskState.CANCELLED:  # the policy served before the input ended
            continue
        cancelled += 1
        asked = sum(s.endswith("?") for s in said)
        assert outcome.questions == asked == answers + 1  # the last one went unanswered
        assert outcome.qa_cost > 0 and outcome.questions_per_dialog == [outcome.questions]
    assert cancelled  # the case under test happened


class ConfirmsWith:
    """A typed person who answers the dialog truthfully and "Is that right?" from a script."""

    def __init__(self, *confirmations: str) -> None:
        self.person = Typed(40)
        self.rec = self.person.rec
        self.script = list(confirmations)

    async def listen(self, expect: Expectation):  # type: ignore[no-untyped-def]
        return await self.person.listen(expect)

    async def confirm(self, served):  # type: ignore[no-untyped-def]
        answer = self.script.pop(0) if self.script else "yes"
        return self.rec.recognize(answer, Expectation(PromptKind.CONFIRM, "item", served[0]))


def test_an_unclear_answer_is_asked_again_and_a_no_then_goes_back(policy) -> None:  # type: ignore[no-untyped-def]
    person = ConfirmsWith("what", "no")
    outcome, events, said = asyncio.run(_run(policy, Legs(), 40, person))
    S = TaskState
    assert _states(events)[3:6] == [S.CONFIRMING, S.RETURNING, S.DIALOG]
    again = [s for s in said if s.startswith("Sorry, I did not catch that. Here is")]
    assert len(again) == 1 and again[0].endswith("Is that right?")
    assert outcome.dialogs == 2 and outcome.fulfilled


def test_nothing_usable_twice_leaves_the_delivery_standing(policy) -> None:  # type: ignore[no-untyped-def]
    person = ConfirmsWith("what", "hmm")
    outcome, _, said = asyncio.run(_run(policy, Legs(), 40, person))
    assert outcome.state is TaskState.DONE and outcome.dialogs == 1
    assert sum(s.startswith("Sorry, I did not catch that.") for s in said) == 1


def test_a_second_no_ends_the_delivery_without_promising_to_ask_again(policy) -> None:  # type: ignore[no-untyped-def]
    person = ConfirmsWith("no", "no")
    outcome, _, said = asyncio.run(_run(policy, Legs(), 40, person))
    assert outcome.state is TaskState.FAILED and outcome.dialogs == 2
    assert said.count("Sorry about that. I will go back to the shop and ask again.") == 1
    assert said.count("Sorry about that. I will go back to the shop.") == 1

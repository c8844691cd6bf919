"""One delivery at run time: the dialog with a person, then the legs driven in the simulator.

The flow follows the paper's Figure 2 with a real person in the loop: the dialog manager asks
until its policy serves; the robot drives from the shop to the served room and asks whether
the delivery is right. If not, it drives back to the shop, asks again (a second, real dialog)
and redelivers once. A leg cut short by the simulator dying is reported as ``interrupted``;
the session waits for a simulator to come back and drives the leg again.
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from typing import Protocol

from assistant.dialog.actions import DialogAction
from assistant.dialog.manager import DialogManager
from assistant.dialog.policy import DialogPolicy
from assistant.runtime.console import Console
from assistant.runtime.navigation import LegResult, Legs
from assistant.runtime.publish import RuntimePublisher
from bus.messages import Request, TaskOutcome, TaskState
from speech.phrases import item_phrase, say
from speech.protocols import Expectation, ObservationKind, Recognition

SHOP = "shop"


class Listener(Protocol):
    """Where a person's answers come from (typed lines, recordings, a microphone)."""

    async def listen(self, expect: Expectation) -> Recognition | None:
        """The next answer under `expect`, or None when the input has ended."""
        ...

    async def confirm(self, served: Request) -> Recognition | None:
        """The answer to "Here is your delivery. Is that right?" (yes / no)."""
        ...


Say = Callable[[str], Awaitable[None]]
"""Speak (and print) one robot sentence."""


@dataclass(slots=True)
class SessionOutcome:
    """What one delivery came to (data for the console, the bus and the tests)."""

    task_id: str
    served: Request | None = None
    questions: int = 0
    qa_cost: float = 0.0
    fulfilled: bool = False
    legs: list[LegResult] = field(default_factory=list)
    state: TaskState = TaskState.DONE
    """DONE, CANCELLED (input ended) or FAILED (a leg failed)."""
    dialogs: int = 0
    questions_per_dialog: list[int] = field(default_factory=list)


class DeliverySession:
    """Runs one delivery; every dependency is passed in (no globals, no I/O of its own)."""

    def __init__(self, task_id: str, policy: DialogPolicy, listener: Listener,
                 navigation: Legs, publisher: RuntimePublisher, console: Console,
                 say: Say, resume_timeout_s: float = 60.0) -> None:
        self.task_id = task_id
        self.policy = policy
        self.listener = listener
        self.nav = navigation
        self.pub = publisher
        self.console = console
        self.say = say
        self.resume_timeout_s = resume_timeout_s
        self.outcome = SessionOutcome(task_id)

    async def dialog(self, opening: Recognition | None) -> DialogAction | None:
        """One dialog to a serve action (None when the input ended first)."""
        dm = DialogManager(self.policy)
        action = dm.start()
        rec = opening
        self.outcome.dialogs += 1
        await self.pub.task(self.task_id, TaskState.DIALOG, message="identifying the request")
        if rec is None:
            await self.say(action.text)
        while not action.is_serve:
            if rec is None:
                assert action.expectation is not None  # only SERVE has no expectation
                rec = await self.listener.listen(action.expectation)
                if rec is None:  # the input ended: count what was asked so far
                    self._count(dm)
                    return None
            if rec.error:
                self.console.warn(f"turn {dm.turn + 1}: {rec.error}")
            asked = action
            action = dm.step(rec.observation)
            summary = dm.summary()
            await self.pub.turn(self.task_id, dm.turn, rec, asked, action)
            await self.pub.belief(self.task_id, summary)
            self.console.event(
                "heard", f"  (heard: {_heard(rec)})", task_id=self.task_id, turn=dm.turn,
                text=rec.text, observation=rec.observation.kind.value,
                slots=dict(rec.observation.slots), belief=summary.to_dict())
            rec = None
            await self.say(action.text)
        self._count(dm)
        return action

    def _count(self, dm: DialogManager) -> None:
        self.outcome.questions += dm.questions
        self.outcome.qa_cost += dm.qa_cost
        self.outcome.questions_per_dialog.append(dm.questions)

    async def leg(self, goal: str, request: Request, progress: float,
                  state: TaskState = TaskState.NAVIGATING) -> LegResult:
        """Drive one leg; after an interruption wait for the simulator and drive it again."""
        while True:
            await self.pub.task(self.task_id, state, request, progress,
                                message=f"driving to {goal}")
            result = await self.nav.navigate(self.task_id, goal)
            self.outcome.legs.append(result)
            if not result.interrupted:
                return result
            text = f"delivery {self.task_id} interrupted: {result.message}"
            self.console.warn(text)
            await self.pub.task(self.task_id, TaskState.INTERRUPTED, request, progress,
                                message=result.message)
            if not await self.nav.resume(self.resume_timeout_s):
                return result
            self.console.info(f"simulator is back; driving to {goal} again")

    async def run(self, opening: Recognition | None) -> SessionOutcome:
        """The whole delivery (at most one redelivery)."""
        out = self.outcome
        for attempt in range(2):
            action = await self.dialog(opening if attempt == 0 else None)
            if action is None or action.request is None:
                out.state = TaskState.CANCELLED
                await self.pub.task(self.task_id, TaskState.CANCELLED, message="input ended")
                return out
            served = Request(*action.request)
            out.served = served
            await self.pub.task(self.task_id, TaskState.SERVING, served, 0.1, message=action.text)
            legs = [(served[1], 0.3)] if attempt == 0 else [(served[1], 0.8)]
            for goal, progress in legs:
                result = await self.leg(goal, served, progress)
                if not result.success:
                    out.state = TaskState.FAILED
                    self.console.warn(f"delivery {self.task_id}: the leg to {goal} failed "
                                      f"({result.status.value}: {result.message})")
                    await self.say(f"Sorry, I could not get to {say('room', goal)}.")
                    await self._return_to_shop(served)
                    await self.pub.task(self.task_id, TaskState.FAILED, served, 1.0,
                                        outcome=TaskOutcome.NOT_FULFILLED,
                                        message=f"could not reach {goal}")
                    return out
            person = say("person", served[2]).title()
            await self.say(f"Here is {item_phrase(served[0])} for {person} "
                           f"in {say('room', served[1])}. Is that right?")
            answer = await self.listener.confirm(served)
            if answer is None or answer.observation.kind is not ObservationKind.NO:
                out.fulfilled = True
                out.state = TaskState.DONE
                await self._return_to_shop(served)
                await self.pub.task(self.task_id, TaskState.DONE, served, 1.0,
                                    outcome=TaskOutcome.FULFILLED)
                return out
            await self.say("Sorry about that. I will go back to the shop and ask again.")
            back = await self.leg(SHOP, served, 0.5, state=TaskState.RETURNING)
            if not back.success:
                break
            opening = None
        out.state = TaskState.FAILED
        await self.pub.task(self.task_id, TaskState.FAILED, out.served, 1.0,
                            outcome=TaskOutcome.NOT_FULFILLED)
        return out

    async def _return_to_shop(self, served: Request) -> None:
        result = await self.leg(SHOP, served, 0.9, state=TaskState.RETURNING)
        if not result.success:
            self.console.warn(f"could not return to the shop: {result.status.value}")


def _heard(rec: Recognition) -> str:
    kind = rec.observation.kind.value
    slots = dict(rec.observation.slots)
    return kind + (f" {slots}" if slots else "")


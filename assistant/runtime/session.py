"""One delivery at run time: the lifecycle (`assistant.delivery`) driven with a real person.

The lifecycle says what comes next; this session does it: it runs the dialog with the person,
drives each leg through `Legs` (the bus and the navigation stack, or the grid simulator), asks
whether the delivery is right, and says and publishes what happens. Every state the delivery
enters goes on ``task`` as one `TaskEvent`. A leg cut short by the simulator dying is reported
as ``interrupted``; the session waits for a simulator to come back and drives the leg again.
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from typing import Protocol

from assistant.delivery.confirmation import Verdict, judge
from assistant.delivery.lifecycle import DIALOGS, Delivery, Leg
from assistant.dialog.actions import DialogAction
from assistant.dialog.manager import DialogManager
from assistant.dialog.pomdp import TYPED, ObservationParams
from assistant.dialog.protocols import Policy
from assistant.runtime.console import Console
from assistant.runtime.navigation import Legs
from assistant.runtime.publish import RuntimePublisher
from bus.messages import NavResult, Request, TaskState
from sim_world.map_model import SHOP
from speech.phrases import item_phrase, say
from speech.protocols import Expectation, Recognition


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

CONFIRM_ASKS = 2
"""Times "Is that right?" is asked while nothing usable comes back (silence, a rejected
hypothesis); after that the delivery stands, as when the input ends: nobody said no."""


@dataclass(slots=True)
class SessionOutcome:
    """What one delivery came to (data for the console, the bus and the tests)."""

    task_id: str
    delivery: Delivery = field(default_factory=Delivery)
    """The lifecycle's last state."""
    questions: int = 0
    qa_cost: float = 0.0
    questions_per_dialog: list[int] = field(default_factory=list)

    @property
    def state(self) -> TaskState:
        """DONE, FAILED or CANCELLED once the session has run."""
        return self.delivery.state

    @property
    def fulfilled(self) -> bool:
        """The person confirmed the delivery."""
        return self.delivery.fulfilled

    @property
    def served(self) -> Request | None:
        """What the latest dialog served (None when none did)."""
        return self.delivery.served

    @property
    def legs(self) -> tuple[NavResult, ...]:
        """Every leg's result, in order (the drive home included)."""
        return self.delivery.results

    @property
    def dialogs(self) -> int:
        """Dialogs begun."""
        return self.delivery.dialogs


class DeliverySession:
    """Runs one delivery; every dependency is passed in (no globals, no I/O of its own)."""

    def __init__(self, task_id: str, policy: Policy, listener: Listener,
                 navigation: Legs, publisher: RuntimePublisher, console: Console,
                 say: Say, resume_timeout_s: float = 60.0,
                 channel: ObservationParams = TYPED) -> None:
        self.task_id = task_id
        self.policy = policy
        self.listener = listener
        self.nav = navigation
        self.pub = publisher
        self.console = console
        self.say = say
        self.resume_timeout_s = resume_timeout_s
        self.channel = channel
        """The channel the answers are heard through (the dialog's): it says how far a heard
        "no" to "Is that right?" is believed (`assistant.delivery.confirmation`)."""
        self.outcome = SessionOutcome(task_id)

    async def run(self, opening: Recognition | None) -> SessionOutcome:
        """The whole delivery (at most one redelivery), one task event per state entered."""
        d = self.outcome.delivery
        message = _message(d)
        while True:
            self.outcome.delivery = d
            await self.pub.delivery(self.task_id, d, message)
            if d.finished:
                return self.outcome
            d, message = await self._step(d, opening)
            opening = None

    async def _step(self, d: Delivery, opening: Recognition | None) -> tuple[Delivery, str]:
        """Do what state `d` asks for; the next state and its task event's message."""
        match d.state:
            case TaskState.DIALOG:
                action = await self.dialog(opening)
                if action is None or action.request is None:
                    return d.cancel(), "input ended"
                return d.serve(Request(*action.request)), action.text
            case TaskState.SERVING:
                d = d.depart()
            case TaskState.CONFIRMING:
                d = await self._confirm(d)
            case TaskState.INTERRUPTED:
                d = await self._resume(d)
            case _:
                d = await self._drive(d)
        return d, _message(d)

    async def dialog(self, opening: Recognition | None) -> DialogAction | None:
        """One dialog to a serve action (None when the input ended first)."""
        dm = DialogManager(self.policy)
        action = dm.start()
        rec = opening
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

    async def _drive(self, d: Delivery) -> Delivery:
        leg = d.leg
        assert leg is not None  # NAVIGATING and RETURNING always have a leg

        async def driving(done: float, line: str) -> None:
            await self.pub.task(self.task_id, d.state, d.request, leg.progress_at(done),
                                message=line)

        result = await self.nav.navigate(self.task_id, leg.goal, progress=driving)
        after = d.leg_ended(result)
        if after.state is TaskState.INTERRUPTED:
            self.console.warn(f"delivery {self.task_id} interrupted: {result.message}")
        elif not result.success:
            await self._failed(leg, result)
        return after

    async def _resume(self, d: Delivery) -> Delivery:
        leg = d.leg
        assert leg is not None  # INTERRUPTED always has the leg cut short
        available = await self.nav.resume(self.resume_timeout_s)
        if available:
            self.console.info(f"simulator is back; driving to {leg.goal} again")
        else:
            await self._failed(leg, d.results[-1])
        return d.resumed(available)

    async def _failed(self, leg: Leg, result: NavResult) -> None:
        if leg.goal == SHOP:
            self.console.warn(f"could not return to the shop ({result.status.value}"
                              f"{': ' + result.message if result.message else ''})")
            return
        self.console.warn(f"delivery {self.task_id}: the leg to {leg.goal} failed "
                          f"({result.status.value}: {result.message})")
        await self.say(f"Sorry, I could not get to {say('room', leg.goal)}.")

    async def _confirm(self, d: Delivery) -> Delivery:
        served = d.served
        assert served is not None  # CONFIRMING follows a serve
        person = say("person", served.person).title()
        question = (f"Here is {item_phrase(served.item)} for {person} "
                    f"in {say('room', served.room)}. Is that right?")
        await self.say(question)
        verdict = Verdict.RIGHT  # the input ended: nobody said no
        for ask in range(CONFIRM_ASKS):
            if ask:
                await self.say(f"Sorry, I did not catch that. {question}")
            answer = await self.listener.confirm(served)
            if answer is None:
                break
            judged = judge(answer.observation, self.channel)
            self.console.event(
                "confirmation", f"  (heard: {_heard(answer)}; the delivery is "
                f"{judged.verdict.value})", task_id=self.task_id, text=answer.text,
                observation=answer.observation.kind.value,
                confidence=answer.observation.confidence, verdict=judged.verdict.value,
                p_right=judged.p_right)
            verdict = judged.verdict
            if verdict is not Verdict.UNCLEAR:
                break
        right = verdict is not Verdict.WRONG
        after = d.confirmed(right)
        if not right:
            asks_again = after.dialogs < DIALOGS  # a second dialog follows the drive back
            await self.say("Sorry about that. I will go back to the shop"
                           f"{' and ask again' if asks_again else ''}.")
        return after


def _message(d: Delivery) -> str:
    """The one line a task event carries for the state `d` has entered."""
    if d.state is TaskState.DIALOG:
        return "identifying the request"
    if d.state in (TaskState.NAVIGATING, TaskState.RETURNING) and d.leg is not None:
        return f"driving to {d.leg.goal}"
    if d.state is TaskState.INTERRUPTED and d.results:
        return d.results[-1].message
    if d.state is TaskState.CONFIRMING:
        return "asking whether the delivery is right"
    if d.state is TaskState.FAILED and d.failed_leg is not None:
        return f"could not reach {d.failed_leg.goal}"
    return ""


def _heard(rec: Recognition) -> str:
    kind = rec.observation.kind.value
    slots = dict(rec.observation.slots)
    return kind + (f" {slots}" if slots else "")

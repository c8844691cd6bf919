"""What the runtime puts on the bus: belief, dialog turns, task lifecycle, knowledge updates.

With a `Mirror` (``run --ros2``: `assistant.runtime.ros2.StateMirror`) belief, dialog turns and
task events also go out as ROS 2 messages, beside our keys.
"""

from __future__ import annotations

from collections.abc import Callable

from assistant.delivery.lifecycle import Delivery
from assistant.dialog.actions import DialogAction
from assistant.dialog.belief import BeliefSummary
from bus.keys import Keys
from bus.messages import (
    Belief,
    DialogTurn,
    KnowledgeUpdate,
    LearnedRate,
    Request,
    RequestProbability,
    TaskEvent,
    TaskOutcome,
    TaskState,
)
from bus.protocols import Transport
from speech.protocols import Recognition

Mirror = Callable[[Belief | DialogTurn | TaskEvent], None]
"""Also publishes one of the runtime's messages elsewhere (as ROS 2 messages)."""


class RuntimePublisher:
    """Typed publishing for the runtime's keys; the stamp comes from one injected clock."""

    def __init__(self, bus: Transport, keys: Keys, clock: Callable[[], float],
                 mirror: Mirror | None = None) -> None:
        self.bus = bus
        self.keys = keys
        self.clock = clock
        self.mirror = mirror

    async def _out(self, key: str, msg: Belief | DialogTurn | TaskEvent) -> None:
        await self.bus.publish(key, msg)
        if self.mirror is not None:
            self.mirror(msg)

    async def task(self, task_id: str, state: TaskState, request: Request | None = None,
                   progress: float = 0.0, outcome: TaskOutcome | None = None,
                   message: str = "") -> None:
        """A lifecycle event on ``task`` (e.g. ``"-"``, INTERRUPTED when the simulator dies)."""
        await self._out(self.keys.task, TaskEvent(
            stamp=self.clock(), task_id=task_id, state=state, request=request,
            progress=progress, outcome=outcome, message=message))

    async def delivery(self, task_id: str, delivery: Delivery, message: str = "") -> None:
        """The state a delivery has just entered, on ``task`` (its outcome once finished)."""
        await self.task(task_id, delivery.state, delivery.request, delivery.progress,
                        delivery.outcome if delivery.finished else None, message)

    async def turn(self, task_id: str, turn: int, rec: Recognition, action: DialogAction,
                   next_action: DialogAction) -> None:
        """One dialog turn on ``dialog``: what was heard and what the robot does next."""
        await self._out(self.keys.dialog, DialogTurn(
            stamp=self.clock(), task_id=task_id, turn=turn, heard=rec.text,
            confidence=float(rec.observation.confidence),
            observation=rec.observation.kind.value, action=next_action.kind.value,
            utterance=next_action.text, slots=dict(rec.observation.slots)))

    async def belief(self, task_id: str, s: BeliefSummary) -> None:
        """The belief after a turn on ``belief``."""
        await self._out(self.keys.belief, Belief(
            stamp=self.clock(), task_id=task_id, turn=s.turn,
            marginals={k: dict(v) for k, v in s.marginals.items()},
            top=tuple(RequestProbability(request=Request(*r), probability=float(p))
                      for r, p in s.top),
            entropy=float(s.entropy)))

    async def knowledge(self, version: int, rates: list[tuple[str, float, int, dict[str, str]]],
                        episodes: int, transitions: int, message: str) -> None:
        """A knowledge-base update on ``knowledge``."""
        await self.bus.publish(self.keys.knowledge, KnowledgeUpdate(
            stamp=self.clock(), version=version,
            rates=tuple(LearnedRate(area=a, success_rate=float(p), trials=int(n), factors=f)
                        for a, p, n, f in rates),
            episodes=episodes, transitions=transitions, message=message))

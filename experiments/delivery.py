"""Deliveries in the experiments: simulated people and simulated legs through the one lifecycle.

`deliver` runs one delivery and `deliver_batch` many at once (dialogs in lock step, legs in
batches); both follow `assistant.delivery.lifecycle.Delivery` without the drive home, and
score it with its `delivery_reward`. The simulated person knows the true request, so the
experiments answer the robot's "Is that right?" with ``served == truth`` and let the dialog
after a wrong delivery serve the truth (the paper assumes it is identified the second time).

Legs are driven by anything that satisfies `LegRunner` (one leg) or `BatchLegRunner` (many
legs with the same start and goal at once): `experiments.dialog_world.GridLegRunner` runs the
robot's policies in the grid simulator.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import numpy.typing as npt

from assistant.delivery.lifecycle import Delivery, Leg, delivery_reward, navigation_reward
from assistant.dialog.manager import DialogManager
from bus.messages import NavResult, NavStatus, Request, TaskState
from experiments.person import PersonChannel, SimulatedPerson
from experiments.simulate import DialogBatch, ExperimentPolicy, run_dialogs

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True, slots=True)
class NavBatch:
    """The results of n legs with the same start and goal, as arrays (one entry per leg)."""

    success: BoolArray
    """The leg arrived."""
    steps: IntArray
    """Moves driven."""
    cost: FloatArray
    """Summed cost of the moves (positive)."""
    truncated: BoolArray
    """The step limit cut the leg off (a failed leg that is not truncated was trapped)."""


class LegRunner(Protocol):
    """Drives one leg between two regions ("shop", "room1", ...)."""

    def navigate(self, start: str, goal: str) -> NavResult:
        """Drive from `start` to `goal` and report what happened."""
        ...


class BatchLegRunner(Protocol):
    """Drives many legs with the same start and goal at once."""

    def navigate_batch(self, start: str, goal: str, n: int) -> NavBatch:
        """Drive `n` independent legs from `start` to `goal`."""
        ...


@dataclass(frozen=True, slots=True)
class DeliveryOutcome:
    """One delivery: the dialog's result, the legs driven, and the overall reward."""

    request: Request
    served: Request
    qa_cost: float
    questions: int
    truncated: bool
    legs: tuple[NavResult, ...]
    fulfilled: bool
    reward: float
    transcript: tuple[tuple[str, str], ...] = field(default=())
    """(robot sentence, what was heard) per turn."""

    @property
    def identified(self) -> bool:
        """The first dialog served the true request."""
        return self.request == self.served


def drive_with_truth(first: Request, truth: Request, drive: Callable[[Leg], NavResult]
                     ) -> Delivery:
    """Take a delivery through the lifecycle when the truth is known.

    Args:
        first: What the first dialog served.
        truth: The true request: the second dialog serves it, and a delivery is right when
            it serves it.
        drive: Drives one leg.

    Returns:
        The finished delivery.
    """
    d = Delivery(return_home=False)
    while not d.finished:
        match d.state:
            case TaskState.DIALOG:
                d = d.serve(first if d.dialogs == 1 else truth)
            case TaskState.SERVING:
                d = d.depart()
            case TaskState.CONFIRMING:
                d = d.confirmed(d.served == truth)
            case TaskState.INTERRUPTED:  # simulated legs can always be driven again
                d = d.resumed(True)
            case _:
                assert d.leg is not None  # NAVIGATING and RETURNING always have a leg
                d = d.leg_ended(drive(d.leg))
    return d


_ARRIVED = NavResult(stamp=0.0, task_id="", success=True, steps=0, cost=0.0,
                     status=NavStatus.SUCCEEDED)


def planned_legs(first: Request, truth: Request) -> tuple[Leg, ...]:
    """The legs a delivery drives when every leg arrives; a failed leg ends it (a prefix)."""
    legs: list[Leg] = []

    def arrive(leg: Leg) -> NavResult:
        legs.append(leg)
        return _ARRIVED

    drive_with_truth(first, truth, arrive)
    return tuple(legs)


def deliver(policy: ExperimentPolicy, person: SimulatedPerson, runner: LegRunner,
            rmax: float = 100.0) -> DeliveryOutcome:
    """Run one delivery with a simulated person and a leg runner.

    Args:
        policy: The dialog policy.
        person: Answers the robot's questions (knows the true request).
        runner: Drives the navigation legs.
        rmax: The navigation task's arrival bonus / failure penalty.

    Returns:
        The delivery's outcome.
    """
    model = policy.model
    dm = DialogManager(policy, name_likelier=False)
    action = dm.start()
    transcript: list[tuple[str, str]] = []
    while not action.is_serve:
        assert action.expectation is not None  # only SERVE has none
        obs = person.answer(action.expectation)
        heard = obs.kind.value + ("" if not obs.slots else " " + str(dict(obs.slots)))
        transcript.append((action.text, heard))
        action = dm.step(obs)
    served = Request(*(action.request or model.requests[0]))
    request = Request(*person.request)
    d = drive_with_truth(served, request, lambda leg: runner.navigate(leg.start, leg.goal))
    transcript.append((action.text, ""))
    reward = d.reward(dm.qa_cost, model.success_reward, model.failure_penalty, rmax)
    return DeliveryOutcome(request, served, dm.qa_cost, dm.questions, action.truncated,
                           d.results, d.fulfilled, reward, tuple(transcript))


@dataclass(frozen=True, slots=True)
class DeliveryBatch:
    """Many simulated deliveries (arrays, one entry per delivery)."""

    dialog: DialogBatch
    fulfilled: BoolArray
    nav_reward: FloatArray
    nav_steps: IntArray
    reward: FloatArray
    """Overall reward (`assistant.delivery.lifecycle.delivery_reward`)."""


def deliver_batch(
    policy: ExperimentPolicy,
    truth: IntArray,
    runner: BatchLegRunner,
    rng: np.random.Generator,
    channel: PersonChannel | None = None,
    rmax: float = 100.0,
) -> DeliveryBatch:
    """Run one delivery per true request in `truth`: dialogs in lock step, legs batched.

    Each (true, served) pair's legs come from the lifecycle (`planned_legs`). The i-th legs
    of all deliveries are grouped by (start, goal) and driven as batches, in sorted order; a
    leg is only driven when the previous leg of the same delivery arrived, so a delivery is
    fulfilled exactly when all its legs arrive.
    """
    model = policy.model
    d = run_dialogs(policy, truth, rng, channel)
    m, n = truth.size, model.n
    requests = [Request(*r) for r in model.requests]
    pairs, inverse = np.unique(truth * n + d.served, return_inverse=True)
    plans = [planned_legs(requests[int(p) % n], requests[int(p) // n]) for p in pairs]
    ok = np.ones(m, dtype=bool)
    nav_cost = np.zeros(m)
    nav_steps = np.zeros(m, dtype=np.int64)
    for i in range(max(len(plan) for plan in plans)):
        has = np.array([len(plan) > i for plan in plans])[inverse]
        starts = np.array([plan[i].start if len(plan) > i else "" for plan in plans])[inverse]
        goals = np.array([plan[i].goal if len(plan) > i else "" for plan in plans])[inverse]
        todo = has & ok
        legs = {(str(s), str(g)) for s, g in zip(starts[todo], goals[todo], strict=True)}
        for s, g in sorted(legs):
            rows = np.flatnonzero(todo & (starts == s) & (goals == g))
            out = runner.navigate_batch(s, g, rows.size)
            ok[rows] &= out.success
            nav_cost[rows] += out.cost
            nav_steps[rows] += out.steps
    reward = delivery_reward(d.qa_cost, ok, nav_cost, model.success_reward,
                             model.failure_penalty, rmax)
    return DeliveryBatch(d, ok, navigation_reward(ok, nav_cost, rmax), nav_steps, reward)

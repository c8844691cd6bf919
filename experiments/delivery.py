"""A delivery task: dialog identifies the request, navigation fulfils it (with redelivery).

Lifecycle (the paper's Figure 2): the dialog serves `<item, room, person>`; the robot drives from
the shop to the served room. If the served request was wrong, it drives back to the shop,
re-identifies the request (assumed correct the second time, as in the paper) and drives to the
right room. The delivery is fulfilled only if the dialog and every navigation leg succeed.

Navigation is anything that satisfies `Navigator` (one task) or `BatchNavigator` (many tasks
at once, for experiments): the grid simulator with a learned policy (`experiments`),
or the pybullet world at run time.

Overall reward of one delivery (what `bench table1` reports):
``reward = -qa_cost + (success_reward if fulfilled else -failure_penalty) + nav_reward`` with
``nav_reward = (rmax if fulfilled else -rmax) - step_cost * (moves of every leg driven)``: the
delivery's navigation task earns its bonus once, on arriving at the true room, or its penalty
once, when a leg is trapped or cut off; the legs to a wrong room and back only cost moves.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import numpy.typing as npt

from assistant.dialog.manager import DialogManager
from assistant.dialog.policy import DialogPolicy
from experiments.person import PersonChannel, SimulatedPerson
from experiments.simulate import DialogBatch, run_dialogs

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]

SHOP = "shop"


@dataclass(frozen=True, slots=True)
class NavOutcome:
    """The result of one navigation task (expected failures are data, not exceptions)."""

    success: bool
    steps: int
    cost: float
    """Sum of per-move costs (positive)."""
    reward: float = 0.0
    """The navigation task's total reward (bonus or penalty included)."""


@dataclass(frozen=True, slots=True)
class NavBatch:
    """Outcomes of n navigation tasks with the same start and goal."""

    success: BoolArray
    steps: IntArray
    cost: FloatArray
    reward: FloatArray


class Navigator(Protocol):
    """Executes one navigation task between two regions ("shop", "room1", ...)."""

    def navigate(self, start: str, goal: str) -> NavOutcome:
        """Drive from `start` to `goal` and report what happened."""
        ...


class BatchNavigator(Protocol):
    """Executes many navigation tasks with the same start and goal at once."""

    def navigate_batch(self, start: str, goal: str, n: int) -> NavBatch:
        """Run `n` independent tasks from `start` to `goal`."""
        ...


@dataclass(frozen=True, slots=True)
class DeliveryOutcome:
    """One delivery: the dialog's result, the legs driven, and the overall reward."""

    request: tuple[str, str, str]
    served: tuple[str, str, str]
    qa_cost: float
    questions: int
    truncated: bool
    legs: tuple[NavOutcome, ...]
    fulfilled: bool
    reward: float
    transcript: tuple[tuple[str, str], ...] = field(default=())
    """(robot sentence, what was heard) per turn."""

    @property
    def identified(self) -> bool:
        """The first dialog served the true request."""
        return self.request == self.served


def _legs_plan(request: tuple[str, str, str], served: tuple[str, str, str]
               ) -> list[tuple[str, str]]:
    if request == served:
        return [(SHOP, request[1])]
    return [(SHOP, served[1]), (served[1], SHOP), (SHOP, request[1])]


def deliver(policy: DialogPolicy, person: SimulatedPerson, navigator: Navigator,
            rmax: float = 100.0) -> DeliveryOutcome:
    """Run one delivery with a simulated person and a navigator.

    Args:
        policy: The dialog policy.
        person: Answers the robot's questions (knows the true request).
        navigator: Executes the navigation legs.
        rmax: The navigation task's arrival bonus / failure penalty.

    Returns:
        The delivery's outcome.
    """
    model = policy.model
    dm = DialogManager(policy)
    action = dm.start()
    transcript: list[tuple[str, str]] = []
    while not action.is_serve:
        assert action.expectation is not None  # only SERVE has none
        obs = person.answer(action.expectation)
        heard = obs.kind.value + ("" if not obs.slots else " " + str(dict(obs.slots)))
        transcript.append((action.text, heard))
        action = dm.step(obs)
    served = action.request or model.requests[0]
    request: tuple[str, str, str] = person.request  # type: ignore[assignment]
    legs: list[NavOutcome] = []
    for start, goal in _legs_plan(request, served):
        leg = navigator.navigate(start, goal)
        legs.append(leg)
        if not leg.success:
            break
    fulfilled = all(leg.success for leg in legs) and len(legs) == len(_legs_plan(request, served))
    nav_reward = (rmax if fulfilled else -rmax) - sum(leg.cost for leg in legs)
    reward = (-dm.qa_cost + (model.success_reward if fulfilled else -model.failure_penalty)
              + nav_reward)
    transcript.append((action.text, ""))
    return DeliveryOutcome(request, served, dm.qa_cost, dm.questions, action.truncated,
                           tuple(legs), fulfilled, reward, tuple(transcript))


@dataclass(frozen=True, slots=True)
class DeliveryBatch:
    """Many simulated deliveries (arrays, one entry per delivery)."""

    dialog: DialogBatch
    fulfilled: BoolArray
    nav_reward: FloatArray
    nav_steps: IntArray
    reward: FloatArray
    """Overall reward (see the module docstring)."""


def deliver_batch(
    policy: DialogPolicy,
    truth: IntArray,
    navigator: BatchNavigator,
    rng: np.random.Generator,
    channel: PersonChannel | None = None,
    rmax: float = 100.0,
) -> DeliveryBatch:
    """Run one delivery per true request in `truth`: dialogs in lock step, legs batched.

    Navigation legs are grouped by (start, goal) and run as batches; a leg is only attempted
    when the previous leg of the same delivery succeeded.
    """
    model = policy.model
    d = run_dialogs(policy, truth, rng, channel)
    m = truth.size
    rooms = np.array([r[1] for r in model.requests])
    true_room, served_room = rooms[truth], rooms[d.served]
    wrong = ~d.correct
    ok = np.ones(m, dtype=bool)
    nav_reward = np.zeros(m)
    nav_steps = np.zeros(m, dtype=np.int64)
    legs = [(np.full(m, SHOP), served_room, np.ones(m, dtype=bool)),
            (served_room, np.full(m, SHOP), wrong),
            (np.full(m, SHOP), true_room, wrong)]
    for starts, goals, needed in legs:
        todo = needed & ok
        pairs = {(str(s), str(g)) for s, g in zip(starts[todo], goals[todo], strict=True)}
        for s, g in sorted(pairs):
            rows = np.flatnonzero(todo & (starts == s) & (goals == g))
            out = navigator.navigate_batch(s, g, rows.size)
            ok[rows] &= out.success
            nav_reward[rows] -= out.cost
            nav_steps[rows] += out.steps
    dialog_reward = np.where(ok, model.success_reward, -model.failure_penalty)
    nav_reward += np.where(ok, rmax, -rmax)
    reward = -d.qa_cost + dialog_reward + nav_reward
    return DeliveryBatch(d, ok, nav_reward, nav_steps, reward)

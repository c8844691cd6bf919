"""The delivery lifecycle (the paper's Figure 2) as a pure state machine: no I/O, no asyncio.

A delivery starts in a dialog (`TaskState.DIALOG`). When the dialog serves a request the robot
says what it will deliver (SERVING), drives to the served room (NAVIGATING) and asks whether
the delivery is right (CONFIRMING). "Yes" fulfils it. "No" sends the robot back to the shop
(RETURNING) for a second dialog and one redelivery; a second "no" leaves it unfulfilled. A leg
that fails (trapped by walkers, out of steps) leaves it unfulfilled at once. A leg cut short
(INTERRUPTED: the simulator went away) is driven again once legs can be driven, or else
counts as failed. With ``return_home`` (the runtime) the robot then drives back to the shop,
a leg outside the delivery's navigation task, before the delivery ends DONE or FAILED; the
experiments end it at once.

A `Delivery` is a frozen value and each event returns the next one: `serve`, `cancel`,
`depart`, `leg_ended`, `resumed`, `confirmed`. An event that the current state does not expect
is a bug in the driver (`RuntimeError`). Two drivers share it: `assistant.runtime.session` (a
person, legs over the bus) and `experiments.delivery` (simulated people and the grid
simulator; they know the truth, so the confirmation is ``served == truth`` and the second
dialog serves the truth, as the paper assumes).

Overall reward of one delivery (what `bench table1` reports), `delivery_reward`:
``-qa_cost + (success_reward if fulfilled else -failure_penalty) + navigation_reward``, with
``navigation_reward = (rmax if fulfilled else -rmax) - nav_cost`` and ``nav_cost`` the summed
cost (moves) of the legs of the delivery's navigation task (`Leg.counted`): the task earns its
bonus once, on arriving at the true room, or its penalty once, when a leg fails; the legs to a
wrong room and back only cost moves. Both reward functions take numpy arrays as well as
numbers, so that a batch of deliveries is scored in one call.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from bus.messages import NavResult, NavStatus, Request, TaskOutcome, TaskState
from sim_world.map_model import SHOP

DIALOGS = 2
"""Dialogs a delivery may have: the first, and one after a wrong delivery (one redelivery)."""

TO_ROOM_PROGRESS = (0.3, 0.8)
"""The delivery's progress while driving to the served room, after the first / second dialog."""
BACK_PROGRESS = 0.5
"""The delivery's progress while driving back to the shop after a "no"."""
HOME_PROGRESS = 0.9
"""The delivery's progress while driving home once the outcome is decided otherwise."""
LEG_SPAN = 0.1
"""How far the delivery's progress moves over one leg, for drivers that report a leg's own
progress (Nav2's feedback): every leg's span stays below the next state's progress."""

_TERMINAL = frozenset({TaskState.DONE, TaskState.FAILED, TaskState.CANCELLED})
_DRIVING = frozenset({TaskState.NAVIGATING, TaskState.RETURNING})
_PROGRESS = {TaskState.DIALOG: 0.0, TaskState.SERVING: 0.1, TaskState.DONE: 1.0,
             TaskState.FAILED: 1.0, TaskState.CANCELLED: 0.0}


@dataclass(frozen=True, slots=True)
class Leg:
    """One navigation leg the delivery asks its driver to drive."""

    start: str
    """The last region the robot reached (where the leg starts when nothing went wrong)."""
    goal: str
    """The region to drive to."""
    state: TaskState
    """NAVIGATING (to the served room) or RETURNING (to the shop)."""
    progress: float
    """The delivery's progress while the leg is driven, in [0, 1]."""
    counted: bool = True
    """Part of the delivery's navigation task (its cost counts in the reward); False for the
    drive home after the outcome is decided."""

    def progress_at(self, done: float) -> float:
        """The delivery's progress with ``done`` (in [0, 1]) of this leg driven."""
        return min(1.0, self.progress + LEG_SPAN * min(1.0, max(0.0, done)))


@dataclass(frozen=True, slots=True)
class Delivery:
    """One delivery's lifecycle state; every event returns the next `Delivery`."""

    return_home: bool = True
    """Drive back to the shop once the outcome is decided (the runtime; not the experiments)."""
    state: TaskState = TaskState.DIALOG
    """Where the delivery is."""
    dialogs: int = 1
    """Dialogs begun so far (1 or 2)."""
    served: Request | None = None
    """The request the latest dialog served."""
    at: str = SHOP
    """The last region the robot reached."""
    leg: Leg | None = None
    """The leg to drive (NAVIGATING, RETURNING), cut short (INTERRUPTED) or just driven."""
    results: tuple[NavResult, ...] = ()
    """Every leg's result, in order (an interrupted leg driven again appears twice)."""
    nav_cost: float = 0.0
    """Summed cost of the counted legs driven."""
    outcome: TaskOutcome | None = None
    """Decided once fulfilled or not (possibly before the drive home)."""
    failed_leg: Leg | None = None
    """The leg whose failure decided the outcome, if one did."""

    # --- what the driver reads ----------------------------------------------------------------

    @property
    def finished(self) -> bool:
        """DONE, FAILED or CANCELLED: nothing more to drive or ask."""
        return self.state in _TERMINAL

    @property
    def fulfilled(self) -> bool:
        """The person has (or will have, once home) what they asked for."""
        return self.outcome is TaskOutcome.FULFILLED

    @property
    def progress(self) -> float:
        """The delivery's progress in its current state, in [0, 1]."""
        if self.leg is not None and self.state not in _PROGRESS:
            return self.leg.progress
        return _PROGRESS[self.state]

    @property
    def request(self) -> Request | None:
        """The request a task event names: the served one, except in a dialog or cancelled."""
        if self.state in (TaskState.DIALOG, TaskState.CANCELLED):
            return None
        return self.served

    def reward(self, qa_cost: float, success_reward: float, failure_penalty: float,
               rmax: float) -> float:
        """The overall reward of a DONE or FAILED delivery (see `delivery_reward`)."""
        self._expect("score", TaskState.DONE, TaskState.FAILED)
        return float(delivery_reward(qa_cost, self.fulfilled, self.nav_cost, success_reward,
                                     failure_penalty, rmax))

    # --- events -------------------------------------------------------------------------------

    def serve(self, request: Request) -> Delivery:
        """The dialog served `request`: announce it (SERVING)."""
        self._expect("serve", TaskState.DIALOG)
        return dataclasses.replace(self, state=TaskState.SERVING, served=request)

    def cancel(self) -> Delivery:
        """The input ended before the dialog served anything (CANCELLED, no outcome)."""
        self._expect("cancel", TaskState.DIALOG)
        return dataclasses.replace(self, state=TaskState.CANCELLED, leg=None)

    def depart(self) -> Delivery:
        """Set off for the served room (NAVIGATING)."""
        self._expect("depart", TaskState.SERVING)
        assert self.served is not None  # SERVING always has a served request
        leg = Leg(self.at, self.served.room, TaskState.NAVIGATING,
                  TO_ROOM_PROGRESS[self.dialogs - 1])
        return dataclasses.replace(self, state=TaskState.NAVIGATING, leg=leg)

    def leg_ended(self, result: NavResult) -> Delivery:
        """The current leg ended with `result`."""
        self._expect("end a leg", *_DRIVING)
        leg = self.leg
        assert leg is not None  # NAVIGATING and RETURNING always have a leg
        d = dataclasses.replace(
            self, results=(*self.results, result),
            nav_cost=(self.nav_cost + result.cost) if leg.counted else self.nav_cost)
        if result.status is NavStatus.INTERRUPTED:
            return dataclasses.replace(d, state=TaskState.INTERRUPTED)
        if not result.success:
            return d._leg_failed(leg)
        d = dataclasses.replace(d, at=leg.goal)
        if not leg.counted:  # home after the outcome was decided
            return d._end()
        if leg.state is TaskState.NAVIGATING:
            return dataclasses.replace(d, state=TaskState.CONFIRMING)
        # back at the shop after a wrong delivery: ask again
        return dataclasses.replace(d, state=TaskState.DIALOG, dialogs=d.dialogs + 1, leg=None)

    def resumed(self, available: bool) -> Delivery:
        """After an interruption: legs can be driven again (drive the leg again) or not (fail)."""
        self._expect("resume", TaskState.INTERRUPTED)
        leg = self.leg
        assert leg is not None  # INTERRUPTED always has the leg that was cut short
        if available:
            return dataclasses.replace(self, state=leg.state)
        return self._leg_failed(leg)

    def confirmed(self, right: bool) -> Delivery:
        """The person's answer to "Is that right?"."""
        self._expect("confirm", TaskState.CONFIRMING)
        if right:
            return dataclasses.replace(self, outcome=TaskOutcome.FULFILLED)._home(HOME_PROGRESS)
        if self.dialogs < DIALOGS:
            return self._drive(Leg(self.at, SHOP, TaskState.RETURNING, BACK_PROGRESS))
        return dataclasses.replace(self, outcome=TaskOutcome.NOT_FULFILLED)._home(BACK_PROGRESS)

    # --- internals ----------------------------------------------------------------------------

    def _expect(self, event: str, *states: TaskState) -> None:
        if self.state not in states:
            raise RuntimeError(f"delivery lifecycle: cannot {event} in state {self.state}")

    def _drive(self, leg: Leg) -> Delivery:
        return dataclasses.replace(self, state=leg.state, leg=leg)

    def _leg_failed(self, leg: Leg) -> Delivery:
        if not leg.counted:  # the drive home failed; the outcome stands
            return self._end()
        d = dataclasses.replace(self, outcome=TaskOutcome.NOT_FULFILLED, failed_leg=leg)
        # Stuck on the way to a room: drive home. Stuck on the way home: nothing more to try.
        return d._home(HOME_PROGRESS) if leg.goal != SHOP else d._end()

    def _home(self, progress: float) -> Delivery:
        if not self.return_home:
            return self._end()
        return self._drive(Leg(self.at, SHOP, TaskState.RETURNING, progress, counted=False))

    def _end(self) -> Delivery:
        state = TaskState.DONE if self.fulfilled else TaskState.FAILED
        return dataclasses.replace(self, state=state)


# --- the reward, for one delivery or a batch --------------------------------------------------

Number = Any
"""A float or a numpy array of them (the reward functions broadcast)."""


def navigation_reward(fulfilled: Number, nav_cost: Number, rmax: float
                      ) -> npt.NDArray[np.float64]:
    """The delivery's navigation task: ``(rmax if fulfilled else -rmax) - nav_cost``."""
    return np.asarray(np.where(fulfilled, rmax, -rmax) - nav_cost, dtype=np.float64)


def delivery_reward(qa_cost: Number, fulfilled: Number, nav_cost: Number,
                    success_reward: float, failure_penalty: float, rmax: float
                    ) -> npt.NDArray[np.float64]:
    """The overall reward of deliveries (see the module docstring); broadcasts over arrays.

    Args:
        qa_cost: The dialogs' question cost.
        fulfilled: Whether the delivery was fulfilled.
        nav_cost: Summed cost of the legs of the navigation task (moves).
        success_reward: The dialog's reward of a fulfilled serve.
        failure_penalty: The dialog's penalty of an unfulfilled one (positive).
        rmax: The navigation task's arrival bonus / failure penalty.

    Returns:
        The reward, shaped like the broadcast inputs (a 0-d array for numbers).
    """
    dialog = np.where(fulfilled, success_reward, -failure_penalty)
    return np.asarray(-qa_cost + dialog + navigation_reward(fulfilled, nav_cost, rmax),
                      dtype=np.float64)

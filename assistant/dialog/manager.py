"""The dialog manager of one delivery: opening, questions, belief after each turn, then serve."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from assistant.dialog import actions as act
from assistant.dialog.actions import DialogAction
from assistant.dialog.belief import OPENING, BeliefSummary, summary
from assistant.dialog.pomdp import ActionKind
from assistant.dialog.protocols import Policy
from speech.protocols import SLOTS, Observation

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class Turn:
    """One completed turn: what the robot did, what it heard, the belief afterwards."""

    action: DialogAction
    observation: Observation
    belief: BeliefSummary


class DialogManager:
    """Runs one dialog with a solved policy (flat or scaled: `protocols.Policy`).

    Usage: ``a = dm.start()``; then, while ``not a.is_serve``: say ``a.text``, recognise the
    answer under ``a.expectation`` and call ``a = dm.step(observation)``. After 20 (the model's
    `max_turns`) questions the manager serves the most likely request (``a.truncated``).
    """

    def __init__(self, policy: Policy, top_k: int = 3, name_likelier: bool = True) -> None:
        """Create a manager.

        Args:
            policy: The solved dialog policy (recompute it when the knowledge base changes).
            top_k: How many top requests summaries list.
            name_likelier: Confirm a slot of two values by naming the likelier one
                (`_likelier_confirmation`). The experiments turn it off: their simulated
                people do not hear the wording, and their published figures come from the
                policy's own choice draw for draw.
        """
        self.policy = policy
        self.model = policy.model
        self.top_k = top_k
        self.name_likelier = name_likelier
        self.belief: FloatArray = self.model.prior.copy()
        self.questions = 0
        self.qa_cost = 0.0
        self.history: list[Turn] = []
        self.pending: DialogAction | None = None
        self.served: DialogAction | None = None

    @property
    def turn(self) -> int:
        """Observations processed so far (the opening answer is turn 1)."""
        return len(self.history)

    @property
    def done(self) -> bool:
        """The dialog has served."""
        return self.served is not None

    def summary(self) -> BeliefSummary:
        """The current belief summary (the bus's `belief` key)."""
        return summary(self.belief, self.model, self.turn, self.top_k)

    def start(self) -> DialogAction:
        """Reset to the prior and return the opening "How can I help you?"."""
        self.belief = self.model.prior.copy()
        self.questions = 0
        self.qa_cost = 0.0
        self.history = []
        self.served = None
        self.pending = act.opening()
        return self.pending

    def step(self, observation: Observation) -> DialogAction:
        """Take the answer to the pending action and return the next action.

        Raises:
            RuntimeError: `start()` was not called, or the dialog has already served.
        """
        if self.pending is None:
            raise RuntimeError("DialogManager.step before start() or after serving")
        pending = self.pending
        index = OPENING if pending.index < 0 else pending.index
        self.belief = self.policy.update(self.belief, index, observation)
        self.history.append(Turn(pending, observation, self.summary()))
        return self._next()

    def _likelier_confirmation(self, index: int) -> int:
        """The confirmation to ask instead of `index`: of the likelier value, for two values.

        In a slot of two values, "Is this delivery for Bob?" and "Is this delivery for John?"
        tell the same (a yes to one is a no to the other, through the same channel at the same
        cost), so which one the policy returns is the solver's tie. Naming the value the person
        did not say sounds as if the robot misheard; the likelier one is named instead. A
        slot's confirmations are adjacent, in value order (`pomdp.action_specs`).
        """
        spec = self.model.actions[index]
        if not self.name_likelier or spec.kind is not ActionKind.CONFIRM or spec.slot is None:
            return index
        k = SLOTS.index(spec.slot)
        values = self.model.values[k]
        if len(values) != 2:
            return index
        mine = values.index(str(spec.value))
        mass = np.bincount(self.model.value_index[:, k], weights=self.belief, minlength=2)
        return index if mass[1 - mine] <= mass[mine] else index + 1 - 2 * mine

    def _next(self) -> DialogAction:
        index, truncated = self.policy.act(self.belief, self.questions)
        nxt = act.from_index(self.model, self._likelier_confirmation(index), truncated)
        if nxt.is_serve:
            self.served = nxt
            self.pending = None
        else:
            self.questions += 1
            self.qa_cost += nxt.cost
            self.pending = nxt
        return nxt

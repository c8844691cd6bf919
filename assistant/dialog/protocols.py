"""What a dialog manager needs of a model and a policy, whichever planner solved it.

Two implementations: the flat POMDP (`assistant.dialog.policy.DialogPolicy` on a
`pomdp.DialogModel`, point-based value iteration over every request) and the summary-space
manager (`assistant.dialog.scaled.ScaledPolicy`, planning on per-slot features whose number does
not grow with the vocabulary). `DialogManager`, the runtime's delivery sessions, `chat` and the
experiments talk to either through these two protocols.

Both share one action layout (`pomdp.ActionKind`): the general questions (one per slot), the
confirmations (one per value of every slot), then one serve per request, so action indices mean
the same under both and `actions.from_index` words either's actions.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import numpy.typing as npt

from assistant.dialog.pomdp import ActionSpec
from speech.protocols import Observation

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


class RequestSpace(Protocol):
    """The requests a dialog is about, their prior and the actions over them."""

    @property
    def requests(self) -> tuple[tuple[str, str, str], ...]:
        """Every request (item, room, person), in the knowledge base's order."""

    @property
    def values(self) -> tuple[tuple[str, ...], ...]:
        """Per slot (`speech.protocols.SLOTS` order) its values."""

    @property
    def value_index(self) -> IntArray:
        """[n, 3]: index of each request's value within each slot."""

    @property
    def prior(self) -> FloatArray:
        """[n]: the P-log prior over the requests."""

    @property
    def actions(self) -> tuple[ActionSpec, ...]:
        """Questions, confirmations, then one serve per request (module docstring)."""

    @property
    def ask_cost(self) -> float:
        """Cost of a general question."""

    @property
    def confirm_cost(self) -> float:
        """Cost of a confirming question."""

    @property
    def max_turns(self) -> int:
        """Questions after which the most likely request is served (truncation)."""

    @property
    def n(self) -> int:
        """Number of requests."""


class Policy(Protocol):
    """A solved dialog policy: what to do at a belief, and how a belief takes an answer."""

    @property
    def model(self) -> RequestSpace:
        """The model the policy was solved on."""

    def act(self, b: FloatArray, questions_asked: int) -> tuple[int, bool]:
        """(action index, truncated) at belief `b` ([n]) after `questions_asked` questions."""

    def update(self, b: FloatArray, action: int, obs: Observation) -> FloatArray:
        """Bayes' rule for one answer (`action`: an action index or `belief.OPENING`)."""

"""What the runtime knows and decides with: the map, the knowledge base and the policies from it.

`RobotKnowledge` holds the pieces that change when the robot learns. Idle learning
(`assistant.runtime.learning`) writes new pr-atoms into the knowledge base; the runtime then
calls `solve_next` in a thread, beside whatever the robot is doing, which solves the next
dialog policy when the knowledge base's version moved and keeps it aside; `adopt`, called on
the loop between deliveries only, makes it the policy of the next delivery, so a dialog never
changes policy half-way. `rebuild_policy` solves and adopts at once (start-up, first practice).
Navigation policies are derived per goal from the same knowledge, cached by version. Learning
and re-solving never overlap: the runtime starts the next learning session after the re-solve.
"""

from __future__ import annotations

import threading
from collections.abc import Mapping

import numpy as np

from assistant.dialog.pomdp import ObservationParams
from assistant.dialog.protocols import Policy
from assistant.runtime.wiring import runtime_policy
from assistant.settings import DialogKind
from reasoning.construction import DELIVERY_LEG
from reasoning.protocols import KnowledgeSource
from reasoning.store import LearnedKnowledge
from sim_world.map_model import OfficeMap
from speech.protocols import Expectation, PromptKind, Recognition
from speech.text_recognizer import TextRecognizer

NAV_POLICY_CACHE = 64
"""Navigation policies kept (per knowledge version, goal and factor values) before the cache
is emptied: a delivery needs a handful, and a stale version's are never asked for again."""


COLD_EVERY = 10
"""Every tenth re-solve is cold (fresh belief points, every point backed up): warm re-solves
chain plans from plans, and a cold one now and then keeps the chain from drifting."""


class RobotKnowledge:
    """The office, its knowledge base, the dialog policy solved from it, navigation policies."""

    def __init__(self, office: OfficeMap, kb: KnowledgeSource, params: ObservationParams,
                 policy_seed: np.random.SeedSequence,
                 dialog: DialogKind = DialogKind.FLAT) -> None:
        """Hold the knowledge; no policy yet (`rebuild_policy` solves the first).

        Args:
            office: The map the knowledge base reasons about.
            kb: The knowledge base (human knowledge plus learned pr-atoms).
            params: The recognition channel the dialog model assumes.
            policy_seed: The policy-solve stream (`assistant.seeds.Streams.policy`): every
                solve starts from it afresh, so the same knowledge gives the same policy.
            dialog: Which dialog manager plans (`DialogKind`).
        """
        self.dialog = dialog
        self.office = office
        self.kb = kb
        self.params = params
        self.policy_seed = policy_seed
        self.text = TextRecognizer(kb.vocabulary)
        self._policy: Policy | None = None
        self._policy_version = -1
        self._next: tuple[Policy, int] | None = None
        """Solved by `solve_next` (with its knowledge version), not yet adopted; one tuple, so
        the loop reads it whole while a thread may be solving the one after."""
        self._solved_version = -1
        self._warm = 0
        """Warm re-solves since the last cold one (`COLD_EVERY`)."""
        """The knowledge version of the newest solve (adopted or not)."""
        self._policies: dict[tuple[int, tuple[int, int], tuple[tuple[str, str], ...]],
                             np.ndarray] = {}
        self._lock = threading.Lock()
        """Held by a solve (seconds): one solve at a time."""
        self._swap = threading.Lock()
        """Held while the solved policy is handed over (microseconds)."""

    @property
    def policy(self) -> Policy:
        """The dialog policy in use: the last one `rebuild_policy` solved or `adopt` adopted."""
        if self._policy is None:
            raise RuntimeError("no dialog policy yet: call rebuild_policy first")
        return self._policy

    @property
    def policy_version(self) -> int:
        """The knowledge base version the policy in use was solved from (-1: none yet)."""
        return self._policy_version

    def rebuild_policy(self) -> bool:
        """Re-solve the dialog policy if the knowledge base version changed; True if it did.

        Blocking (plingo and the solver): the runtime calls it in a thread.
        """
        with self._lock:
            if self.kb.version == self._policy_version:
                return False
            version = self.kb.version
            self._policy = runtime_policy(self.kb, self.office, self.params, self.policy_seed,
                                          dialog=self.dialog)
            with self._swap:
                self._policy_version = self._solved_version = version
                self._next = None
            return True

    def solve_next(self) -> bool:
        """Solve the next dialog policy if the knowledge moved since the last solve; keep it aside.

        Blocking: the runtime calls it in a thread while the robot talks with its current
        policy. The solve is warm, from the newest policy solved so far
        (`assistant.dialog.warm`). True if a policy was solved; `adopt` puts it to use.
        """
        with self._lock:
            version = self.kb.version
            if version == self._solved_version:
                return False
            with self._swap:
                newest = self._policy if self._next is None else self._next[0]
            self._warm = (self._warm + 1) % COLD_EVERY
            policy = runtime_policy(self.kb, self.office, self.params, self.policy_seed,
                                    previous=newest if self._warm else None,
                                    dialog=self.dialog)
            with self._swap:
                self._next, self._solved_version = (policy, version), version
            return True

    def adopt(self) -> bool:
        """Between deliveries: use the policy `solve_next` solved, if there is one (True)."""
        with self._swap:  # held for two assignments only: never blocks the loop for long
            ready, self._next = self._next, None
        if ready is None:
            return False
        self._policy, self._policy_version = ready
        return True

    def recognize_text(self, text: str) -> Recognition:
        """A typed or bus request under the opening grammar."""
        return self.text.recognize(text, Expectation(PromptKind.REQUEST))

    def policy_for(self, goal: tuple[int, int], factors: Mapping[str, str]) -> np.ndarray:
        """Navigation policy to `goal` on the task MDP reasoned from the knowledge base."""
        key = (self.kb.version, goal, tuple(sorted(factors.items())))
        cached = self._policies.get(key)
        if cached is None:
            evidence = {k: [v] for k, v in factors.items()} or None
            mdp = self.kb.navigation_model(evidence).with_goal(goal)
            cached = DELIVERY_LEG.policy(mdp)
            if len(self._policies) > NAV_POLICY_CACHE:
                self._policies.clear()
            self._policies[key] = cached
        return cached


def learned_rates(learned: LearnedKnowledge) -> list[tuple[str, float, int, dict[str, str]]]:
    """Success rate per (area, factor values), pooled over moves, for the ``knowledge`` key."""
    return [(area, counts[0] / sum(counts), sum(counts), dict(factors))
            for (area, factors), counts in learned.pooled().items()]

"""What the runtime knows and decides with: the map, the knowledge base and the policies from it.

`RobotKnowledge` holds the pieces that change when the robot learns. Idle learning
(`assistant.runtime.learning`) writes new pr-atoms into the knowledge base; the runtime then
calls `rebuild_policy`, which re-solves the dialog policy when the knowledge base's version
moved, so the next delivery already asks differently. Navigation policies are derived per goal
from the same knowledge, cached by version. Learning and re-solving never overlap: the runtime
re-solves between learning sessions, and `rebuild_policy` is safe to call from a thread.
"""

from __future__ import annotations

import threading
from collections.abc import Mapping

import numpy as np

from assistant.dialog.policy import DialogPolicy
from assistant.dialog.pomdp import ObservationParams
from assistant.runtime.wiring import runtime_policy
from reasoning.construction import DELIVERY_LEG
from reasoning.protocols import KnowledgeSource
from sim_world.map_model import OfficeMap
from speech.protocols import Expectation, PromptKind, Recognition
from speech.text_recognizer import TextRecognizer

NAV_POLICY_CACHE = 64
"""Navigation policies kept (per knowledge version, goal and factor values) before the cache
is emptied: a delivery needs a handful, and a stale version's are never asked for again."""


class RobotKnowledge:
    """The office, its knowledge base, the dialog policy solved from it, navigation policies."""

    def __init__(self, office: OfficeMap, kb: KnowledgeSource, params: ObservationParams,
                 policy_seed: np.random.SeedSequence) -> None:
        """Hold the knowledge; no policy yet (`rebuild_policy` solves the first).

        Args:
            office: The map the knowledge base reasons about.
            kb: The knowledge base (human knowledge plus learned pr-atoms).
            params: The recognition channel the dialog model assumes.
            policy_seed: The policy-solve stream (`assistant.seeds.Streams.policy`): every
                solve starts from it afresh, so the same knowledge gives the same policy.
        """
        self.office = office
        self.kb = kb
        self.params = params
        self.policy_seed = policy_seed
        self.text = TextRecognizer(kb.vocabulary)
        self._policy: DialogPolicy | None = None
        self._policy_version = -1
        self._policies: dict[tuple[int, tuple[int, int], tuple[tuple[str, str], ...]],
                             np.ndarray] = {}
        self._lock = threading.Lock()

    @property
    def policy(self) -> DialogPolicy:
        """The dialog policy of the knowledge base's version at the last `rebuild_policy`."""
        if self._policy is None:
            raise RuntimeError("no dialog policy yet: call rebuild_policy first")
        return self._policy

    def rebuild_policy(self) -> bool:
        """Re-solve the dialog policy if the knowledge base version changed; True if it did.

        Blocking (plingo and the solver): the runtime calls it in a thread.
        """
        with self._lock:
            if self.kb.version == self._policy_version:
                return False
            self._policy = runtime_policy(self.kb, self.office, self.params, self.policy_seed)
            self._policy_version = self.kb.version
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

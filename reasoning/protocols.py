"""What the reasoning package offers in-process: the shapes its consumers code against.

`reasoning.kb.KnowledgeBase` is the `KnowledgeSource` (the dialog and the runtime read priors,
T^D and task MDPs from it) and `reasoning.learning.IdleLearner` the `Learner` (the runtime runs
it while the robot is idle and interrupts it when a task arrives). The navigation environment a
learner practises in is `nav.protocols.NavEnvironment`.

This module imports value types only (`reasoning.types`, `reasoning.requests`, `nav.mdp`'s
`GridMDP`, `sim_world.map_model`'s `OfficeMap`, `speech.protocols`' `Vocabulary`), never an
implementation: an import-linter contract in `pyproject.toml` holds it to that.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from typing import Protocol, runtime_checkable

import numpy as np

from nav.mdp import GridMDP
from reasoning.requests import Request
from reasoning.types import EpisodeLog, FactorEvidence, LearnedKnowledge, LearnReport
from sim_world.map_model import OfficeMap
from speech.protocols import Vocabulary


@runtime_checkable
class KnowledgeSource(Protocol):
    """Priors, navigation models and delivery success reasoned from human + learned knowledge."""

    version: int
    vocabulary: Vocabulary
    office: OfficeMap
    """The office the knowledge is about."""

    def busy(self) -> frozenset[tuple[str, str]]:
        """Human knowledge of busy areas: (area, factor value) pairs, no probabilities."""
        ...

    def requests(self) -> list[Request]:
        """Every request in a fixed order."""
        ...

    def request_prior(self) -> np.ndarray:
        """P over `requests()`."""
        ...

    def request_prior_factored(self) -> np.ndarray:
        """The same P over `requests()`, from smaller queries where that is exact."""
        ...

    def factor_distribution(self, factor: str, evidence: Sequence[str] | None = None
                            ) -> dict[str, float]:
        """P(factor value | evidence)."""
        ...

    def navigation_model(self, factors: FactorEvidence | None = None) -> GridMDP:
        """Procedure 2's task MDP (goal-free)."""
        ...

    def navigation_success(self, start: str, goal: str, factors: FactorEvidence | None = None
                           ) -> float:
        """P^N between two regions."""
        ...

    def delivery_success(self, factors: FactorEvidence | None = None) -> np.ndarray:
        """T^D [n, n] (rows: true request, columns: served request)."""
        ...

    def learned(self) -> LearnedKnowledge:
        """The learned counts in effect."""
        ...

    def update(self, learned: LearnedKnowledge) -> int:
        """Merge and save a learning session's counts; the new version."""
        ...


@runtime_checkable
class Learner(Protocol):
    """An interruptible idle-time learner (Procedure 1)."""

    def run(self, stop: threading.Event | None = None,
            on_episode: Callable[[EpisodeLog], None] | None = None) -> LearnReport:
        """Learn until converged, out of budget or `stop` is set; write back; report."""
        ...

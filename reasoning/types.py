"""The value types the reasoning package's protocols speak: learned counts, tasks, reports.

Plain frozen dataclasses with no behaviour beyond arithmetic on their own fields, so that
`reasoning.protocols` and the implementations (`reasoning.kb`, `reasoning.learning`,
`reasoning.store`) can all import them without the protocols importing an implementation.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

FactorEvidence = Mapping[str, Sequence[str]]
"""What is known of the exogenous factors, e.g. ``{"time": ["morning", "noon"]}``."""

FactorKey = tuple[tuple[str, str], ...]
"""(factor name, value) pairs, sorted by name: one condition of the exogenous factors."""


@dataclass(frozen=True, slots=True, order=True)
class Context:
    """What a move's outcome depends on: the area, the values of its factors, the move."""

    area: str
    factors: FactorKey
    """(factor name, value) pairs of the factors that affect `area`, sorted by name."""
    move: str


@dataclass(frozen=True, slots=True)
class OutcomeCounts:
    """How often each outcome (`reasoning.store.OUTCOMES` order) followed a move in a context."""

    context: Context
    counts: tuple[int, ...]

    @property
    def total(self) -> int:
        """Number of samples."""
        return sum(self.counts)


@dataclass(frozen=True, slots=True)
class CellCounts:
    """Raw R-Max counts of one (factor condition, cell, move): kept so learning can resume."""

    factors: FactorKey
    cell: tuple[int, int]
    move: str
    counts: tuple[int, ...]


@dataclass(frozen=True, slots=True)
class LearnedKnowledge:
    """What the robot learned: outcome counts per context (and the raw per-cell counts)."""

    map_name: str
    entries: tuple[OutcomeCounts, ...] = ()
    cells: tuple[CellCounts, ...] = ()
    known_threshold: int = 5
    """R-Max's M: a context with fewer samples is not yet known (no pr-atom is written)."""
    version: int = 0
    meta: Mapping[str, Any] = field(default_factory=dict)
    """Free-form facts about the learning runs (episodes, steps, interrupted), for reports."""
    forgotten: tuple[Context, ...] = ()
    """Contexts whose stored counts a merge drops before taking this session's (the world
    changed there: see `reasoning.learning`). Used by `merge` only; never written to disk."""

    def table(self) -> dict[Context, tuple[int, ...]]:
        """Context -> counts."""
        return {e.context: e.counts for e in self.entries}

    def known(self) -> list[OutcomeCounts]:
        """The entries with at least `known_threshold` samples, sorted by context."""
        return sorted((e for e in self.entries if e.total >= self.known_threshold),
                      key=lambda e: e.context)

    def pooled(self, known_only: bool = False) -> dict[tuple[str, FactorKey], tuple[int, ...]]:
        """Outcome counts per (area, factor values), summed over the moves, sorted.

        What reports show of the learning (`run`'s ``knowledge`` key, `learn`'s table): a
        move's outcome depends on the area far more than on its direction. Groups with no
        samples are left out.

        Args:
            known_only: Pool only the known contexts (at least `known_threshold` samples).
        """
        pooled: dict[tuple[str, FactorKey], list[int]] = {}
        for e in (self.known() if known_only else self.entries):
            acc = pooled.setdefault((e.context.area, e.context.factors), [0] * len(e.counts))
            for i, c in enumerate(e.counts):
                acc[i] += int(c)
        return {group: tuple(counts) for group, counts in sorted(pooled.items())
                if sum(counts)}

    def rates(self) -> dict[Context, tuple[Fraction, ...]]:
        """Known context -> exact outcome frequencies (what the pr-atoms say)."""
        return {e.context: tuple(Fraction(c, e.total) for c in e.counts) for e in self.known()}

    def merge(self, newer: LearnedKnowledge) -> LearnedKnowledge:
        """Combine with a newer session's counts by the refresh rule of `reasoning.store`."""
        table = self.table()
        for ctx in newer.forgotten:
            table.pop(ctx, None)
        for e in newer.entries:
            if (e.total >= newer.known_threshold or e.context not in table
                    or e.total >= sum(table[e.context])):
                table[e.context] = e.counts
            else:
                old = table[e.context]
                table[e.context] = tuple(a + b for a, b in zip(old, e.counts, strict=True))
        cells = {(c.factors, c.cell, c.move): c.counts for c in self.cells}
        for c in newer.cells:
            cells[(c.factors, c.cell, c.move)] = c.counts
        return LearnedKnowledge(
            map_name=newer.map_name,
            entries=tuple(OutcomeCounts(k, v) for k, v in sorted(table.items())),
            cells=tuple(CellCounts(f, cell, m, v) for (f, cell, m), v in sorted(cells.items())),
            known_threshold=newer.known_threshold,
            version=self.version,
            meta=dict(newer.meta),
        )


@dataclass(frozen=True, slots=True)
class Task:
    """A navigation task to practise: from one region to another under fixed factor values."""

    start: str
    goal: str
    condition: FactorKey
    """(factor, value) pairs the world has while practising (e.g. it is morning)."""

    def __str__(self) -> str:
        where = ", ".join(f"{k}={v}" for k, v in self.condition)
        return f"{self.start}->{self.goal}" + (f" ({where})" if where else "")


@dataclass(frozen=True, slots=True)
class EpisodeLog:
    """One practised episode."""

    task: Task
    success: bool
    steps: int
    newly_known: int
    refreshed: int = 0
    """Known pairs whose model the drift rule replaced in this episode."""


@dataclass(frozen=True, slots=True)
class LearnReport:
    """What a session did and what the knowledge base now knows."""

    episodes: tuple[EpisodeLog, ...]
    steps: int
    ended: str
    """Why the session ended: "converged", "episodes" (episode budget), "steps" (step
    budget) or "interrupted" (the stop event)."""
    version: int
    learned: LearnedKnowledge

"""Knowledge extraction through the knowledge base: what R-Max learned reaches new tasks.

The paper's Figure 5 and Procedure 1, lines 5-6: what R-Max learned on one task is written into
the knowledge base (success rates per area and move under the exogenous factors, as pr-atoms
plus counts), and Procedure 2 builds the next task's partial world model from it; R-Max for the
next task starts from that model and explores only what the knowledge base does not know.

The path, one function a step:

1. `learned_from_counts`: an R-Max agent's per-cell counts, pooled by the dependency structure of
   the knowledge base (area, values of the factors affecting the area, move), as
   `LearnedKnowledge` (written with `KnowledgeBase.update`: pr-atoms plus counts).
2. `partial_model`: Procedure 2 (`KnowledgeBase.outcome_model`, plingo) gives every cell its
   area's reasoned outcome distribution under one condition of the factors; a pair is *known*
   when the knowledge base has a pr-atom of its context (at least M samples, or the back-off of
   an area whose other moves are known, as `reasoning.store.pr_atoms` writes them). Because
   the knowledge is per area, a knowledge base that knows an area's rates makes that area's
   pairs known for any task whose route crosses it, also at cells the earlier task never tried.
3. `PartialModel.prior_counts`: the model as R-Max's starting counts (`nav.rmax.RMaxAgent`'s
   ``prior_counts``). Each known pair gets its context's samples spread over the cells of its
   area (at least M), rounded so they sum exactly: the knowledge base's evidence per cell. A
   learner that writes its counts back subtracts these (`observed_counts`), so what the
   knowledge base already held is never counted twice.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from nav.outcomes import ACTIONS, N_ACTIONS
from reasoning.construction import geometry
from reasoning.protocols import KnowledgeSource
from reasoning.store import entries_from_counts
from reasoning.types import CellCounts, Context, FactorKey, LearnedKnowledge
from sim_world.office_map import OfficeMap

_MOVES = tuple(m.value for m in ACTIONS)


def area_factors(office: OfficeMap, area: str, condition: FactorKey) -> FactorKey:
    """The values, under `condition`, of the factors that affect `area` (sorted by name)."""
    values = dict(condition)
    return tuple((f.name, values[f.name]) for f in sorted(office.factors, key=lambda f: f.name)
                 if area in f.affects and f.name in values)


def context_of(office: OfficeMap, condition: FactorKey, cell: tuple[int, int], move: str
               ) -> Context:
    """The knowledge base's context of a move: its cell's area, the area's factors, the move."""
    area = office.area_of(cell)
    return Context(area, area_factors(office, area, condition), move)


def learned_from_counts(office: OfficeMap, counts: Mapping[FactorKey, np.ndarray],
                        m_known: int, meta: Mapping[str, object] | None = None
                        ) -> LearnedKnowledge:
    """Per-cell R-Max counts as knowledge-base entries (Procedure 1, last line).

    Args:
        office: The map (areas and factors).
        counts: Factor condition -> int [S, A, O] counts in `reasoning.construction.geometry`
            state order and nav's action order (one R-Max agent's `counts[i]`).
        m_known: R-Max's M: contexts with fewer samples get no pr-atom.
        meta: Facts about the learning run, kept with the knowledge.
    """
    g = geometry(office)
    rows: list[tuple[Context, tuple[int, ...]]] = []
    cells: list[CellCounts] = []
    for condition, c in counts.items():
        arr = np.asarray(c)
        for s, a in zip(*np.nonzero(arr.sum(axis=-1)), strict=True):
            cell, move = g.cell(int(s)), _MOVES[int(a)]
            vec = tuple(int(v) for v in arr[s, a])
            rows.append((context_of(office, condition, cell, move), vec))
            cells.append(CellCounts(condition, cell, move, vec))
    return LearnedKnowledge(office.name, entries_from_counts(rows), tuple(sorted(
        cells, key=lambda c: (c.factors, c.cell, c.move))), int(m_known), meta=dict(meta or {}))


def known_contexts(learned: LearnedKnowledge) -> dict[Context, int]:
    """The contexts the knowledge base has pr-atoms for, with the samples behind each.

    A context with at least M samples; and every move of an (area, factor values) group where
    some move is known, with the group's pooled samples (the back-off of
    `reasoning.store.pr_atoms`).
    """
    known = {e.context: e.total for e in learned.known()}
    pooled: dict[tuple[str, FactorKey], int] = {}
    for ctx, total in known.items():
        pooled[(ctx.area, ctx.factors)] = pooled.get((ctx.area, ctx.factors), 0) + total
    out = dict(known)
    for (area, factors), total in pooled.items():
        for move in _MOVES:
            out.setdefault(Context(area, factors, move), total)
    return out


@dataclass(frozen=True, slots=True)
class PartialModel:
    """Procedure 2's partial world model of one factor condition, per cell (goal-free)."""

    condition: FactorKey
    probs: np.ndarray
    """float [S, A, O]: each cell's reasoned outcome distribution (its area's, from plingo)."""
    known: np.ndarray
    """bool [S, A]: the knowledge base has a pr-atom for the pair's context."""
    weight: np.ndarray
    """int [S, A]: samples a known pair starts with (0 where unknown)."""

    def prior_counts(self) -> np.ndarray:
        """int32 [S, A, O] counts for `RMaxAgent(prior_counts=...)` (zero where unknown).

        ``probs * weight`` rounded by largest remainders, so each known row sums to its weight
        (at least M, so the pair starts known).
        """
        w = self.weight[..., None].astype(np.float64)
        exact = np.where(self.known[..., None], self.probs * w, 0.0)
        base = np.floor(exact + 1e-9)
        deficit = (self.weight - base.sum(axis=-1)).astype(np.int64)  # [S, A]
        order = np.argsort(-(exact - base), axis=-1, kind="stable")
        rank = np.argsort(order, axis=-1, kind="stable")  # place of each outcome in `order`
        base += (rank < deficit[..., None]) & self.known[..., None]
        return np.asarray(base, dtype=np.int32)

    @property
    def known_share(self) -> float:
        """Share of the (cell, move) pairs that start known."""
        return float(self.known.mean()) if self.known.size else 0.0


def partial_model(kb: KnowledgeSource, condition: FactorKey, m_known: int) -> PartialModel:
    """Procedure 2 for a new task under `condition`: the partial world model R-Max starts from.

    The outcome distributions come from plingo (`navigation_model` with the condition as
    evidence); which pairs are known comes from the pr-atoms the knowledge base holds
    (`known_contexts`). The task (start and goal) does not enter: the model is per area, so it
    serves every task.
    """
    office = kb.office
    g = geometry(office)
    mdp = kb.navigation_model({name: [value] for name, value in condition})
    probs = np.asarray(mdp.prob[:g.n_cells], dtype=np.float64)
    contexts = known_contexts(kb.learned())
    names = office.area_names
    area_idx = np.asarray(office.area_grid[g.cells[:, 1], g.cells[:, 0]])
    cells_in = np.bincount(area_idx, minlength=len(names))
    known = np.zeros((g.n_cells, N_ACTIONS), dtype=bool)
    weight = np.zeros((g.n_cells, N_ACTIONS), dtype=np.int64)
    for i, area in enumerate(names):
        rows = area_idx == i
        if not rows.any():
            continue
        factors = area_factors(office, area, condition)
        for a, move in enumerate(_MOVES):
            total = contexts.get(Context(area, factors, move))
            if total is not None:
                known[rows, a] = True
                weight[rows, a] = max(int(m_known), -(-total // int(cells_in[i])))
    return PartialModel(condition, probs, known, weight)


def observed_counts(counts: np.ndarray, prior: np.ndarray, drifted: np.ndarray) -> np.ndarray:
    """What an agent that started from `prior` observed itself, int [..., S, A, O].

    Its counts less the prior, except where the drift rule replaced a pair's model (those
    counts are all fresh).
    """
    c = np.asarray(counts, dtype=np.int64)
    fresh = np.maximum(c - np.asarray(prior, dtype=np.int64), 0)
    return np.asarray(np.where(np.asarray(drifted)[..., None], c, fresh), dtype=np.int32)

"""Knowledge extraction through the knowledge base: known answers on the tiny office.

The knowledge base is a fake here (its Procedure 2 is `build_navigation_mdp` over hand-set
rates); `tests/integration/test_reasoning_extraction.py` runs the same path on real plingo.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from nav.mdp import GridMDP
from nav.outcomes import ACTIONS, N_OUTCOMES
from reasoning.construction import build_navigation_mdp, geometry
from reasoning.extraction import (
    known_contexts,
    learned_from_counts,
    observed_counts,
    partial_model,
)
from reasoning.store import MOVES
from reasoning.types import Context, FactorEvidence, LearnedKnowledge, OutcomeCounts
from sim_world.office_map import OfficeMap

BA1 = (3, 0, 0, 1, 1)  # what the knowledge base learned of one move in ba1
NOON = (("time", "noon"),)


@dataclass
class _Model:
    areas: tuple[str, ...]
    moves: tuple[str, ...]
    probs: np.ndarray


class FakeKB:
    """The three things `partial_model` reads: the office, Procedure 2, the learned counts."""

    def __init__(self, office: OfficeMap, learned: LearnedKnowledge) -> None:
        self.office = office
        self._learned = learned

    def learned(self) -> LearnedKnowledge:
        return self._learned

    def navigation_model(self, factors: FactorEvidence | None = None) -> GridMDP:
        probs = np.full((len(self.office.area_names), len(MOVES), N_OUTCOMES), 1 / N_OUTCOMES)
        for e in self._learned.known():
            i, j = self.office.area_names.index(e.context.area), MOVES.index(e.context.move)
            probs[i, j] = np.array(e.counts) / e.total
        return build_navigation_mdp(self.office, _Model(self.office.area_names, MOVES, probs))


def _cells_of(office: OfficeMap, area: str) -> np.ndarray:
    g = geometry(office)
    return np.array([office.area_of(g.cell(s)) == area for s in range(g.n_cells)])


def test_a_known_area_makes_the_new_tasks_pairs_there_known(tiny_office: OfficeMap) -> None:
    # the knowledge base knows one move of ba1 (learned at one cell, on another task); a new
    # task crossing ba1 starts with every ba1 pair known at ba1's rates, every other unknown
    learned = LearnedKnowledge(tiny_office.name,
                               (OutcomeCounts(Context("ba1", (), "right"), BA1),),
                               known_threshold=5)
    model = partial_model(FakeKB(tiny_office, learned), NOON, m_known=3)
    ba1 = _cells_of(tiny_office, "ba1")
    assert ba1.sum() == 9
    assert model.known[ba1].all() and not model.known[~ba1].any()
    np.testing.assert_allclose(model.probs[ba1][:, MOVES.index("right")],
                               np.tile(0.2 * np.array(BA1), (9, 1)))
    counts = model.prior_counts()
    assert (counts[ba1].sum(-1) == 3).all() and (counts[~ba1] == 0).all()
    # 3 x (.6, 0, 0, .2, .2) by largest remainders (ties to the first outcome)
    assert counts[ba1][:, MOVES.index("right")].tolist() == [[2, 0, 0, 1, 0]] * 9


def test_an_unknown_context_stays_unknown(tiny_office: OfficeMap) -> None:
    # 4 samples, fewer than the knowledge base's M = 5: no pr-atom, so nothing is known
    learned = LearnedKnowledge(tiny_office.name,
                               (OutcomeCounts(Context("ba1", (), "right"), (4, 0, 0, 0, 0)),),
                               known_threshold=5)
    assert known_contexts(learned) == {}
    model = partial_model(FakeKB(tiny_office, learned), NOON, m_known=3)
    assert not model.known.any() and model.known_share == 0.0


def test_the_elevator_is_known_only_under_the_condition_learned(tiny_office: OfficeMap) -> None:
    learned = LearnedKnowledge(tiny_office.name, tuple(
        OutcomeCounts(Context("elevator", (("time", "morning"),), m), (6, 0, 0, 2, 2))
        for m in MOVES), known_threshold=5)
    lift = _cells_of(tiny_office, "elevator")
    morning = partial_model(FakeKB(tiny_office, learned), (("time", "morning"),), 3)
    noon = partial_model(FakeKB(tiny_office, learned), NOON, 3)
    assert morning.known[lift].all() and not noon.known.any()


def test_weight_spreads_the_areas_samples_over_its_cells(tiny_office: OfficeMap) -> None:
    learned = LearnedKnowledge(tiny_office.name,
                               (OutcomeCounts(Context("ba1", (), "up"), (80, 0, 0, 10, 0)),),
                               known_threshold=5)
    model = partial_model(FakeKB(tiny_office, learned), NOON, 3)
    ba1 = _cells_of(tiny_office, "ba1")
    assert (model.weight[ba1] == 10).all()  # 90 samples over 9 cells
    counts = model.prior_counts()
    assert counts[ba1][:, MOVES.index("up")].tolist() == [[9, 0, 0, 1, 0]] * 9


def test_counts_round_trip_into_contexts_and_back_out(tiny_office: OfficeMap) -> None:
    g = geometry(tiny_office)
    counts = np.zeros((g.n_cells, len(ACTIONS), N_OUTCOMES), dtype=np.int32)
    s = g.state((6, 1))
    counts[s, MOVES.index("right")] = (4, 1, 0, 0, 0)
    counts[g.state((7, 1)), MOVES.index("right")] = (2, 0, 0, 1, 0)
    learned = learned_from_counts(tiny_office, {NOON: counts}, m_known=3)
    assert learned.table() == {Context("ba1", (), "right"): (6, 1, 0, 1, 0)}
    assert len(learned.cells) == 2 and learned.known_threshold == 3
    prior = counts.copy()
    later = counts.copy()
    later[s, 0] += (1, 0, 0, 0, 0)
    drifted = np.zeros(counts.shape[:2], dtype=bool)
    fresh = observed_counts(later, prior, drifted)
    assert fresh.sum() == 1 and fresh[s, 0, 0] == 1
    drifted[s, 0] = True
    assert observed_counts(later, prior, drifted)[s, 0].tolist() == later[s, 0].tolist()


@pytest.mark.parametrize("weight", [3, 7, 20])
def test_prior_counts_sum_to_the_weight(tiny_office: OfficeMap, weight: int) -> None:
    learned = LearnedKnowledge(tiny_office.name,
                               (OutcomeCounts(Context("open", (), "up"), (97, 1, 1, 1, 0)),),
                               known_threshold=5)
    model = partial_model(FakeKB(tiny_office, learned), NOON, 3)
    w = np.where(model.known, weight, 0)
    forced = type(model)(model.condition, model.probs, model.known, w)
    assert (forced.prior_counts().sum(-1) == w).all()

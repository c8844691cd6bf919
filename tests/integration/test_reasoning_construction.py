"""Procedure 2 and T^D on real plingo: the reasoned mixture equals a hand-built one."""

from pathlib import Path

import numpy as np
import pytest

from nav.mdp import GridMDP
from nav.outcomes import ACTIONS, GridGeometry
from reasoning.construction import build_navigation_mdp, cell_area_index, model_counts
from reasoning.kb import KnowledgeBase
from reasoning.store import OUTCOMES, Context, LearnedKnowledge, OutcomeCounts
from sim_world.office_map import OfficeMap, load_map

DATA = Path(__file__).resolve().parents[1] / "unit" / "reasoning" / "data"
MOVES = [m.value for m in ACTIONS]

# counts per outcome (intended, veer_left, veer_right, stay, trapped)
OPEN = (18, 1, 1, 0, 0)
BA1 = (12, 1, 1, 4, 2)
ELEVATOR = {"morning": (4, 2, 2, 0, 2), "noon": (8, 1, 1, 0, 0), "afternoon": (10, 0, 0, 0, 0)}


def _learned(office: OfficeMap) -> LearnedKnowledge:
    entries = []
    for m in MOVES:
        entries.append(OutcomeCounts(Context("open", (), m), OPEN))
        entries.append(OutcomeCounts(Context("ba1", (), m), BA1))
        for t, c in ELEVATOR.items():
            entries.append(OutcomeCounts(Context("elevator", (("time", t),), m), c))
    return LearnedKnowledge(office.name, tuple(entries), known_threshold=5)


def _p(counts: tuple[int, ...]) -> np.ndarray:
    c = np.array(counts, dtype=float)
    return c / c.sum()


@pytest.fixture(scope="module")
def office() -> OfficeMap:
    return load_map(DATA / "tiny_office.toml")


@pytest.fixture(scope="module")
def kb(office: OfficeMap, tmp_path_factory: pytest.TempPathFactory) -> KnowledgeBase:
    kb = KnowledgeBase.load(office, state_dir=tmp_path_factory.mktemp("state"))
    kb.update(_learned(office))
    return kb


def test_reasoned_mixture_equals_hand_built(kb: KnowledgeBase) -> None:
    model = kb.outcome_model({"time": ["morning", "noon"]})
    single = kb.outcome_model_single_program({"time": ["morning", "noon"]})
    assert single.plingo_calls == 1
    assert np.allclose(model.probs, single.probs, atol=1e-4)  # the factored path = one program
    e = model.areas.index("elevator")
    expected = 0.5 * _p(ELEVATOR["morning"]) + 0.5 * _p(ELEVATOR["noon"])
    for j in range(4):
        assert model.probs[e, j] == pytest.approx(expected, abs=1e-4)
    assert model.probs[model.areas.index("ba1"), 0] == pytest.approx(_p(BA1), abs=1e-4)
    assert model.factor_probs["time"] == pytest.approx(
        {"morning": 0.5, "noon": 0.5, "afternoon": 0.0}, abs=1e-4)
    full = kb.outcome_model(None)
    expected = sum(_p(c) for c in ELEVATOR.values()) / 3
    assert full.probs[e, 2] == pytest.approx(expected, abs=1e-4)
    assert np.allclose(full.probs, kb.outcome_model_single_program(None).probs, atol=1e-4)
    one = kb.success_rates({"time": ["afternoon"]})
    assert one[("elevator", "up")] == pytest.approx(1.0, abs=1e-4)


def test_unlearned_context_gets_plog_default(office: OfficeMap) -> None:
    kb = KnowledgeBase.load(office)
    model = kb.outcome_model(None)
    assert np.allclose(model.probs, 1 / len(OUTCOMES), atol=1e-4)
    assert not kb.learned().known()
    assert kb.delivery_success().max() < 0.1  # room1 is 3 moves away: 0.06


def test_task_mdp_equals_per_cell_construction(kb: KnowledgeBase, office: OfficeMap) -> None:
    mdp = kb.navigation_model({"time": ["morning", "noon"]})
    g = GridGeometry.from_free(office.free)
    table = {"open": _p(OPEN), "ba1": _p(BA1),
             "elevator": 0.5 * _p(ELEVATOR["morning"]) + 0.5 * _p(ELEVATOR["noon"])}
    per_cell = np.stack([table[office.area_of((int(x), int(y)))] for x, y in g.cells])
    hand = GridMDP.from_outcomes(g, per_cell)
    assert mdp.n_states == hand.n_states
    assert np.array_equal(mdp.next_idx, hand.next_idx)
    assert np.allclose(mdp.prob, hand.prob, atol=1e-4)
    model = kb.outcome_model({"time": ["morning", "noon"]})
    assert np.allclose(build_navigation_mdp(office, model).prob, mdp.prob)
    idx = cell_area_index(office, model.areas)
    assert idx.shape == (g.n_cells,)


def test_delivery_success_properties(kb: KnowledgeBase) -> None:
    reqs = kb.requests()
    td = kb.delivery_success()
    n = len(reqs)
    assert td.shape == (n, n)
    assert ((td >= 0) & (td <= 1 + 1e-9)).all()
    diag = np.diag(td)
    for i, r in enumerate(reqs):
        assert diag[i] == pytest.approx(kb.navigation_success("shop", r.room), abs=1e-9)
        assert (td[i] <= diag[i] + 1e-12).all()  # a wrong serve never helps
    # serving a request to the far room (room5, behind the blocking area and the elevator)
    # instead of the near one (room1) costs more
    i = reqs.index(next(r for r in reqs if r.room == "room2"))
    near = reqs.index(next(r for r in reqs if r.room == "room1"))
    far = reqs.index(next(r for r in reqs if r.room == "room5"))
    assert td[i, far] < td[i, near]
    assert kb.navigation_success("shop", "room5") < kb.navigation_success("shop", "room1")
    # three navigations when wrong
    pn = {r: kb.navigation_success("shop", r) for r in kb.vocabulary.rooms}
    back = kb.navigation_success("room5", "shop")
    assert td[i, far] == pytest.approx(pn["room5"] * back * pn["room2"], abs=1e-9)


def test_mornings_make_deliveries_through_the_elevator_harder(kb: KnowledgeBase) -> None:
    morning = kb.navigation_success("shop", "room5", {"time": ["morning"]})
    afternoon = kb.navigation_success("shop", "room5", {"time": ["afternoon"]})
    assert morning < afternoon - 0.05


def test_model_counts_show_the_complexity_claim(office: OfficeMap) -> None:
    counts = model_counts(office)
    # areas: open, ba1 (no factor) and elevator (time: 3 values)
    assert counts == {"krr_rl": 1 + 1 + 3, "rl_only": 1 + 1 + 2**3}

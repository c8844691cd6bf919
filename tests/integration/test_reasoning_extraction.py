"""Extraction through the knowledge base on real plingo equals a direct Procedure 2 query."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from nav.rmax import RMaxAgent, RMaxConfig
from reasoning.construction import geometry
from reasoning.extraction import learned_from_counts, partial_model
from reasoning.kb import KnowledgeBase
from reasoning.learning import IdleLearner, LearnConfig, Task
from reasoning.store import MOVES
from sim_world.grid_sim import GridSimulator
from sim_world.office_map import OfficeMap, load_map

DATA = Path(__file__).resolve().parents[1] / "unit" / "reasoning" / "data"
NOON = (("time", "noon"),)


def test_kb_extraction_equals_a_direct_procedure_2_query(tmp_path: Path) -> None:
    # R-Max learns shop -> room2 in the grid simulator; its counts go into a knowledge base
    # (pr-atoms + counts on disk) and come back as room5's partial model through plingo
    tiny_office: OfficeMap = load_map(DATA / "tiny_office.toml")
    cfg = RMaxConfig(m_known=3)
    sim = GridSimulator(tiny_office, dict(NOON), np.random.default_rng(4), max_steps=60)
    agent = RMaxAgent(tiny_office.free, tiny_office.region("room2").anchor, cfg)
    for _ in range(25):
        agent.run_episode(sim, tiny_office.shop.anchor, max_steps=61)
    kb = KnowledgeBase.load(tiny_office, state_dir=tmp_path / "state")
    kb.update(learned_from_counts(tiny_office, {NOON: agent.counts[0]}, cfg.m_known))
    assert list((tmp_path / "state").rglob("learned-*.lp"))
    model = partial_model(kb, NOON, cfg.m_known)

    # the direct query: one plingo program with the evidence in it (Procedure 2, line 5)
    direct = kb.outcome_model_single_program({"time": ["noon"]})
    g = geometry(tiny_office)
    for s in range(g.n_cells):
        area = direct.areas.index(tiny_office.area_of(g.cell(s)))
        np.testing.assert_allclose(model.probs[s], direct.probs[area], atol=1e-4)

    # and what is known is what the learned counts say: every area R-Max sampled enough
    pooled = kb.learned().pooled(known_only=True)
    known_areas = {area for (area, _), _ in pooled.items()}
    for s in range(g.n_cells):
        assert model.known[s].all() == (tiny_office.area_of(g.cell(s)) in known_areas)
    # the pr-atoms' exact rates, for a known move of ba1 (which room2's route crosses)
    ba1 = [e for e in kb.learned().known() if e.context.area == "ba1"]
    assert ba1, "the route to room2 crosses ba1"
    e = ba1[0]
    s = next(s for s in range(g.n_cells) if tiny_office.area_of(g.cell(s)) == "ba1")
    np.testing.assert_allclose(model.probs[s, MOVES.index(e.context.move)],
                               np.array(e.counts) / e.total, atol=1e-4)
    # a new task crossing ba1 starts known at cells R-Max never tried there
    tried = agent.counts[0].sum(-1) > 0
    assert (model.known & ~tried).any()


def test_idle_learner_starts_from_the_knowledge_base(tmp_path: Path) -> None:
    # session 1 practises shop -> room2; a later learner on shop -> room5 starts with every
    # pair of the areas the knowledge base knows, and its write-back counts nothing twice
    tiny_office: OfficeMap = load_map(DATA / "tiny_office.toml")
    kb = KnowledgeBase.load(tiny_office, state_dir=tmp_path / "state")
    cfg = LearnConfig(episodes=15, rmax=RMaxConfig(m_known=3), conditions=(NOON,))
    IdleLearner(kb, np.random.default_rng(1), cfg, tasks=[Task("shop", "room2", NOON)]).run()
    before = kb.learned()
    room5 = tiny_office.region("room5").anchor
    fresh = IdleLearner(kb, np.random.default_rng(2), cfg, tasks=[Task("shop", "room5", NOON)])
    agent = fresh.agent(NOON, room5)
    plain = IdleLearner(kb, np.random.default_rng(2), LearnConfig(
        episodes=15, rmax=RMaxConfig(m_known=3), conditions=(NOON,), extraction=False),
        tasks=[Task("shop", "room5", NOON)]).agent(NOON, room5)
    assert agent.known.sum() > plain.known.sum()
    known_areas = {area for (area, _), _ in before.pooled(known_only=True).items()}
    g = geometry(tiny_office)
    for s in range(g.n_cells):
        if tiny_office.area_of(g.cell(s)) in known_areas:
            assert agent.known[0, s].all()
    assert fresh.aggregate().table() == before.table()

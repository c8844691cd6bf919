"""The knowledge base and the idle learner do what `reasoning.protocols` promises consumers."""

import threading
from pathlib import Path

import numpy as np
import pytest

from nav.mdp import GridMDP
from reasoning.kb import KnowledgeBase
from reasoning.learning import IdleLearner, LearnConfig
from reasoning.protocols import KnowledgeSource, Learner
from reasoning.requests import all_requests
from reasoning.types import EpisodeLog
from sim_world.office_map import OfficeMap


def _source(office: OfficeMap, state: Path) -> KnowledgeSource:
    return KnowledgeBase.load(office, state_dir=state)


def test_requests_come_in_a_fixed_order_with_a_prior_over_them(tiny_office: OfficeMap,
                                                                 tmp_path: Path) -> None:
    kb = _source(tiny_office, tmp_path)
    v = kb.vocabulary
    assert kb.requests() == all_requests(v.items, v.rooms, v.persons)
    prior = kb.request_prior()
    assert prior.shape == (len(kb.requests()),)
    assert (prior >= 0).all() and prior.sum() == pytest.approx(1.0)


def test_factor_distributions_are_distributions_over_the_maps_values(tiny_office: OfficeMap,
                                                                     tmp_path: Path) -> None:
    kb = _source(tiny_office, tmp_path)
    dist = kb.factor_distribution("time")
    assert set(dist) == {"morning", "noon", "afternoon"}
    assert sum(dist.values()) == pytest.approx(1.0)
    assert kb.factor_distribution("time", ["noon"]) == pytest.approx(
        {"morning": 0.0, "noon": 1.0, "afternoon": 0.0})


def test_navigation_knowledge_is_a_goal_free_mdp_success_rates_and_td(tiny_office: OfficeMap,
                                                                       tmp_path: Path) -> None:
    kb = _source(tiny_office, tmp_path)
    mdp = kb.navigation_model({"time": ["morning"]})
    assert isinstance(mdp, GridMDP) and mdp.goal is None
    assert np.allclose(mdp.prob.sum(axis=-1), 1.0)
    assert 0.0 <= kb.navigation_success("shop", "room1") <= 1.0
    td = kb.delivery_success()
    n = len(kb.requests())
    assert td.shape == (n, n)
    assert ((td >= 0.0) & (td <= 1.0)).all()


def test_a_learning_session_is_reported_written_back_and_versioned(tiny_office: OfficeMap,
                                                                    tmp_path: Path) -> None:
    kb = _source(tiny_office, tmp_path)
    assert (kb.version, kb.learned().version) == (0, 0)
    seen: list[EpisodeLog] = []
    learner: Learner = IdleLearner(KnowledgeBase.load(tiny_office, state_dir=tmp_path),
                                   np.random.default_rng(0), LearnConfig(episodes=2))
    report = learner.run(on_episode=seen.append)
    assert report.ended == "episodes"
    assert list(report.episodes) == seen and len(seen) == 2
    assert report.steps == sum(e.steps for e in seen)
    assert report.version == 1 and report.learned.version == 1
    assert report.learned.entries  # the practised moves were counted
    # another knowledge source on the same state reads what the session wrote
    assert _source(tiny_office, tmp_path).learned().table() == report.learned.table()


def test_a_stopped_learner_still_writes_back(tiny_office: OfficeMap, tmp_path: Path) -> None:
    kb = KnowledgeBase.load(tiny_office, state_dir=tmp_path)
    stop = threading.Event()
    stop.set()
    report = IdleLearner(kb, np.random.default_rng(0)).run(stop)
    assert (report.ended, report.episodes, report.steps) == ("interrupted", (), 0)
    assert report.version == kb.version == 1


def test_update_merges_counts_into_a_new_version(tiny_office: OfficeMap, tmp_path: Path) -> None:
    kb = _source(tiny_office, tmp_path)
    learner = IdleLearner(KnowledgeBase.load(tiny_office, state_dir=tmp_path / "other"),
                          np.random.default_rng(1), LearnConfig(episodes=1))
    learned = learner.run().learned
    assert kb.update(learned) == 1
    assert kb.version == 1 and kb.learned().table() == learned.table()

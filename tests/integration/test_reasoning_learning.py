"""Procedure 1 on the tiny office: R-Max in the grid simulator, written back to the KB."""

import json
import threading
from pathlib import Path

import numpy as np
import pytest

from assistant.cli import main
from reasoning.kb import KnowledgeBase
from reasoning.learning import (
    EpisodeLog,
    IdleLearner,
    LearnConfig,
    Task,
    conditions_of,
    default_tasks,
    f_a,
    f_v,
)
from reasoning.store import Context
from sim_world.office_map import OfficeMap, load_map

DATA = Path(__file__).resolve().parents[1] / "unit" / "reasoning" / "data"
MAP = DATA / "tiny_office.toml"


@pytest.fixture(scope="module")
def office() -> OfficeMap:
    return load_map(MAP)


def test_guidance_and_tasks(office: OfficeMap) -> None:
    conditions = conditions_of(office)
    assert conditions == [(("time", "morning"),), (("time", "noon"),), (("time", "afternoon"),)]
    tasks = default_tasks(office, conditions)
    assert len(tasks) == 3 * 5 * 2
    kb = KnowledgeBase.load(office)
    assert kb.busy() == frozenset({("elevator", "morning")})
    first = IdleLearner(kb, np.random.default_rng(0), tasks=list(reversed(tasks))).select()
    assert first is not None and first.condition == (("time", "morning"),)  # busy first
    split = f_v(office, tasks[0])
    assert split.endogenous == ("cell",) and split.exogenous == ("time",)
    assert f_a(tasks[0]) == ("up", "down", "left", "right")


def test_learning_writes_known_rates_and_resumes(office: OfficeMap, tmp_path: Path) -> None:
    kb = KnowledgeBase.load(office, state_dir=tmp_path)
    tasks = [Task("shop", "room5", (("time", "morning"),)),
             Task("shop", "room5", (("time", "afternoon"),))]
    learner = IdleLearner(kb, np.random.default_rng(1), LearnConfig(episodes=30), tasks=tasks)
    report = learner.run()
    assert report.version == 1 and kb.version == 1
    assert len(report.episodes) <= 30
    assert any(e.success for e in report.episodes)
    known = report.learned.rates()
    open_up = known[Context("open", (), "right")]
    assert float(open_up[0]) > 0.8  # true: 0.95
    morning = report.learned.table()[Context("elevator", (("time", "morning"),), "right")]
    afternoon = report.learned.table()[Context("elevator", (("time", "afternoon"),), "right")]
    assert morning[0] / sum(morning) < afternoon[0] / sum(afternoon)  # true: 0.45 vs 0.9
    # the reasoner now sees the learned rates
    rates = kb.success_rates({"time": ["afternoon"]})
    assert rates[("open", "right")] == pytest.approx(float(open_up[0]), abs=1e-3)
    # reloading gives the same answers
    again = KnowledgeBase.load(office, state_dir=tmp_path)
    assert again.version == 1
    assert again.success_rates({"time": ["afternoon"]}) == pytest.approx(rates)
    assert np.allclose(again.delivery_success(), kb.delivery_success())
    # a second session resumes from the stored counts: nothing is counted twice
    before = sum(again.learned().table()[Context("open", (), "right")])
    second = IdleLearner(again, np.random.default_rng(2), LearnConfig(episodes=2), tasks=tasks)
    after = second.run().learned.table()[Context("open", (), "right")]
    assert again.version == 2
    assert sum(after) >= before


def test_interrupt_still_writes_back(office: OfficeMap, tmp_path: Path) -> None:
    kb = KnowledgeBase.load(office, state_dir=tmp_path)
    stop = threading.Event()
    seen: list[EpisodeLog] = []

    def on_episode(log: EpisodeLog) -> None:
        seen.append(log)
        if len(seen) == 2:
            stop.set()

    report = IdleLearner(kb, np.random.default_rng(0), LearnConfig(episodes=50)).run(
        stop, on_episode)
    assert report.ended == "interrupted"
    assert len(report.episodes) == 2
    assert report.version == 1 and report.learned.entries


def test_step_budget_truncates_mid_episode(office: OfficeMap, tmp_path: Path) -> None:
    kb = KnowledgeBase.load(office, state_dir=tmp_path)
    report = IdleLearner(kb, np.random.default_rng(0),
                         LearnConfig(episodes=50, steps=15)).run()
    assert report.ended == "steps"
    assert report.steps == 15


def test_learn_command_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["learn", "--map", str(MAP), "--state-dir", str(tmp_path), "--episodes", "4",
                 "--seed", "3", "--json"])
    assert code == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["version"] == 1 and doc["episodes"] == 4 and doc["map"] == "tiny_office"
    assert any(r["area"] == "open" for r in doc["areas"])
    assert main(["learn", "--map", str(MAP), "--state-dir", str(tmp_path), "--episodes", "1"]
                ) == 0
    out = capsys.readouterr().out
    assert "learned knowledge version 2 of map tiny_office" in out
    assert "open" in out


def test_learn_command_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["learn", "--map", str(MAP), "--state-dir", str(tmp_path), "--factor",
                 "time=midnight"]) == 2
    assert "time=morning|noon|afternoon" in capsys.readouterr().err
    assert main(["learn", "--map", str(MAP), "--state-dir", str(tmp_path), "--episodes", "0"]) == 2


def test_one_unlucky_drift_window_does_not_wall_off_an_area() -> None:
    """A lone pair's drift alarm must not erase its area's counts (`confirmed_changes`).

    Seed 0 at br 0.7 with walkers that never trap (`bench table1 --trap 0`) draws a 20-sample
    window of 20 stays (p ~ .72 each) on one ba4 pair. Unconfirmed, that alarm would forget the
    counts of every other ba4 cell in every condition and learn ba4 as a wall; the learned
    route lengths must stay those of the converged model.
    """
    from experiments import dialog_world as dw

    office = load_map(dw.EXPERIMENTS_MAP).with_trap(0.0)
    learned = dw.learned_knowledge(office, 0.7, 0)
    exact = dw.from_simulator(office, 0.7)
    for task, steps in exact.steps.items():
        assert learned.steps[task] == pytest.approx(steps, rel=0.25), task

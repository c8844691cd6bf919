"""Deliveries and the dialog experiments on the real parts: KB (plingo), grid simulator, R-Max."""

import json

import numpy as np
import pytest

from assistant.cli import main
from assistant.delivery import deliver, deliver_batch
from assistant.dialog.from_kb import model_from_kb
from assistant.dialog.person import SimulatedPerson
from assistant.dialog.policy import compute_policy
from assistant.experiments import dialog_world as dw
from reasoning.kb import KnowledgeBase
from sim_world.office_map import load_map


@pytest.fixture(scope="module")
def office():
    return load_map(dw.PAPER_ROUTES_MAP)


def test_grid_navigator_matches_the_models_success_rate(office):
    know = dw.from_simulator(office, 0.5)
    nav = dw.GridNavigator(office.with_blocking_rate(0.5), know, np.random.default_rng(0))
    out = nav.navigate_batch("shop", "room5", 3000)
    assert abs(out.success.mean() - know.p("shop", "room5")) < 0.04
    assert abs(out.steps.mean() - know.steps[("shop", "room5")]) < 2.0
    one = nav.navigate("shop", "room4")
    assert one.steps > 0


def test_every_route_of_the_paper_routes_map_is_risky_and_room5_is_hardest(office):
    know = dw.from_simulator(office, 0.3)
    to_room = {r: know.p("shop", r) for r in office.rooms}
    assert all(p < 1.0 for p in to_room.values())
    assert min(to_room, key=to_room.get) == "room5"


def test_a_delivery_on_the_knowledge_base_model(office):
    kb = KnowledgeBase.load(office)
    know = dw.from_simulator(office, 0.3)
    model = model_from_kb(kb, delivery_success=know.delivery_success(kb.requests()))
    assert model.n == 30
    policy = compute_policy(model, np.random.default_rng(0), n_points=100, refine_points=0,
                            probe_points=0)
    nav = dw.GridNavigator(office.with_blocking_rate(0.3), know, np.random.default_rng(1))
    person = SimulatedPerson(("coke", "room2", "bob"), model, np.random.default_rng(2))
    out = deliver(policy, person, nav)
    assert out.legs and out.transcript[0][0] == "How can I help you?"
    truth = np.random.default_rng(3).choice(model.n, size=200, p=model.prior)
    batch = deliver_batch(policy, truth, nav, np.random.default_rng(4))
    assert batch.reward.shape == (200,)
    assert 0.0 < batch.fulfilled.mean() <= 1.0


def test_bench_trial_writes_text_and_png(tmp_path, capsys):
    assert main(["bench", "trial", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "robot: How can I help you?" in out
    assert (tmp_path / "trial.png").stat().st_size > 1000
    doc = json.loads((tmp_path / "trial.json").read_text())
    assert doc["rows"] and doc["served"]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["table1", "table2", "cdf"])
def test_bench_experiments_small(tmp_path, capsys, name):
    assert main(["bench", name, "--trials", "200", "--out", str(tmp_path)]) == 0
    doc = json.loads((tmp_path / f"{name}.json").read_text())
    assert doc["experiment"] == name and doc["rows"]
    if name == "table1":
        assert {r["policy"] for r in doc["rows"]} == {"static", "krr-rl"}
        assert all("p_value" in r for r in doc["rows"] if r["policy"] == "krr-rl")
    if name == "cdf":
        assert (tmp_path / "cdf.png").exists()

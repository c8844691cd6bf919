"""Deliveries and the dialog experiments on the real parts: KB (plingo), grid simulator, R-Max."""

import json

import numpy as np
import pytest

from assistant.cli import main
from assistant.dialog import serve_model
from assistant.dialog.kb_model import model_from_kb
from assistant.dialog.policy import compute_policy
from bus.messages import NavStatus
from experiments import dialog_world as dw
from experiments.delivery import deliver, deliver_batch
from nav.mdp import GridMDP, success_probability
from nav.outcomes import GridGeometry
from reasoning.construction import DELIVERY_LEG
from reasoning.kb import KnowledgeBase
from sim_world.grid_sim import outcome_table
from sim_world.office_map import load_map
from tests.fixtures.person import channel_person


@pytest.fixture(scope="module")
def office():
    return load_map(dw.PAPER_ROUTES_MAP)


def test_grid_leg_runner_matches_the_models_success_rate(office):
    know = dw.from_simulator(office, 0.5)
    legs = dw.GridLegRunner(office.with_blocking_rate(0.5), know, np.random.default_rng(0))
    out = legs.navigate_batch("shop", "room5", 3000)
    assert abs(out.success.mean() - know.p("shop", "room5")) < 0.04
    assert abs(out.steps.mean() - know.steps[("shop", "room5")]) < 2.0
    assert not (out.success & out.truncated).any()
    one = legs.navigate("shop", "room4")
    assert one.steps > 0 and one.cost == float(one.steps)
    assert (one.status is NavStatus.SUCCEEDED) == one.success


def test_every_route_of_the_paper_routes_map_is_risky_and_room5_is_hardest(office):
    know = dw.from_simulator(office, 0.3)
    to_room = {r: know.p("shop", r) for r in office.rooms}
    assert all(p < 1.0 for p in to_room.values())
    assert min(to_room, key=to_room.get) == "room5"


def _true_leg(office, br, policy, start, goal):
    """(P(arrive), expected moves) of `policy` from region `start` to `goal` at `br`."""
    world = office.with_blocking_rate(br)
    geo = GridGeometry.from_free(world.free)
    probs = outcome_table(world)[geo.cells[:, 1], geo.cells[:, 0]]
    a, b = world.region(start).anchor, world.region(goal).anchor
    mdp = GridMDP.from_outcomes(geo, probs, goal=b)
    return (success_probability(mdp, policy, a, b, serve_model.HORIZON),
            serve_model.expected_moves(mdp, policy, a, b, serve_model.HORIZON))


def _true_success(office, br, policy, start, goal):
    """P(arrive) of `policy` from region `start` to region `goal` in the true world at `br`."""
    return _true_leg(office, br, policy, start, goal)[0]


def test_the_experiments_map_has_route_switches_on_both_sides_of_the_static_br():
    assert dw.EXPERIMENTS_MAP == dw.PAPER_SWITCHES_MAP
    office = load_map(dw.PAPER_SWITCHES_MAP)
    know = {br: dw.from_simulator(office, br) for br in (0.1, 0.3, 0.5, 0.7)}
    for k in know.values():  # every route but room4's service way crosses a blocking area
        assert all(k.p("shop", r) < 0.999 for r in office.rooms if r != "room4")
    for br in (0.5, 0.7):  # room5 is the hardest delivery
        assert min(office.rooms, key=lambda r: know[br].p("shop", r)) == "room5"

    def gain(br, room):  # what KRR-RL's leg earns over the static robot's, at the stake
        value = {}
        for k in (0.3, br):
            p, steps = _true_leg(office, br, know[k].policies[room], "shop", room)
            value[k] = 2 * DELIVERY_LEG.rmax * p - steps
        return value[br] - value[0.3]

    for room in ("room1", "room2", "room3"):  # below 0.3: shorter ways the static robot avoids
        assert gain(0.1, room) > 2.0
        assert know[0.1].p("shop", room) < _true_success(office, 0.1, know[0.3].policies[room],
                                                          "shop", room)
    for room in ("room4", "room5"):  # above 0.3: ways round that the static robot does not take
        for br in (0.5, 0.7):
            assert gain(br, room) > 5.0
            assert know[br].p("shop", room) > _true_success(
                office, br, know[0.3].policies[room], "shop", room) + 0.02


def test_a_delivery_on_the_knowledge_base_model(office):
    kb = KnowledgeBase.load(office)
    know = dw.from_simulator(office, 0.3)
    model = model_from_kb(kb, delivery_success=know.delivery_success(kb.requests()))
    assert model.n == 30
    policy = compute_policy(model, np.random.default_rng(0), n_points=100, refine_points=0,
                            probe_points=0)
    legs = dw.GridLegRunner(office.with_blocking_rate(0.3), know, np.random.default_rng(1))
    person = channel_person(("coke", "room2", "bob"), model, np.random.default_rng(2))
    out = deliver(policy, person, legs)
    assert out.legs and out.transcript[0][0] == "How can I help you?"
    assert out.legs[0].task_id == f"shop->{out.served.room}"
    assert out.fulfilled == all(leg.success for leg in out.legs)
    truth = np.random.default_rng(3).choice(model.n, size=200, p=model.prior)
    batch = deliver_batch(policy, truth, legs, np.random.default_rng(4))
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
@pytest.mark.parametrize("name", ["table1", "table2", "cdf", "caution"])
def test_bench_experiments_small(tmp_path, capsys, name):
    assert main(["bench", name, "--trials", "200", "--out", str(tmp_path)]) == 0
    doc = json.loads((tmp_path / f"{name}.json").read_text())
    assert doc["experiment"] == name and doc["rows"]
    if name == "table1":
        assert {r["policy"] for r in doc["rows"]} == {"static", "krr-rl"}
        assert all("p_value" in r and "p_paired" in r
                   for r in doc["rows"] if r["policy"] == "krr-rl")
    if name == "cdf":
        assert (tmp_path / "cdf.png").exists()
    if name == "caution":
        assert [r["model_br"] for r in doc["rows"]] == sorted(r["model_br"] for r in doc["rows"])
        assert len(doc["claims"]) == 7 and (tmp_path / "caution.png").exists()
        # a robot that learned a riskier world believes its correct serves succeed less often
        td = [r["td_correct"] for r in doc["rows"]]
        assert td[0] > td[-1]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["table1", "caution"])
def test_bench_solver_seeds_small(tmp_path, capsys, name):
    # two solves per policy on the real pipeline; solver seed 0 is the single solve
    assert main(["bench", name, "--trials", "200", "--solver-seeds", "2",
                 "--out", str(tmp_path)]) == 0
    doc = json.loads((tmp_path / f"{name}.json").read_text())
    per = doc["per_solver_seed"]
    assert [p["solver_seed"] for p in per] == [0, 1] and doc["solver_seeds_n"] == 2
    key = "reward" if name == "table1" else "qa_cost"
    assert all(f"{key}_sd" in r and r[f"{key}_sd"] >= 0 for r in doc["rows"])
    assert [r[key] for r in per[0]["rows"]] != [r[key] for r in per[1]["rows"]]
    assert "2 solver seeds (--solver-seeds)" in capsys.readouterr().out

"""`--solver-seeds`: its checks, one distinct solve per solver seed, the spread's arithmetic."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from assistant.cli import main
from assistant.dialog.policy import compute_policy
from assistant.dialog.pomdp import build_model
from bus.errors import BadInputError
from experiments import caution, table1
from experiments.command import check_solver_seeds
from experiments.common import BenchContext
from experiments.spread import aggregate, ci95_factor, solver_rng, spread
from experiments.table1 import SIM_PARAMS


class _Settings:
    seed = 0
    map_path = None
    kb_paths = ()


def _ctx(tmp_path: Path, n: int) -> BenchContext:
    return BenchContext(settings=_Settings(), trials=1, out_dir=tmp_path,  # type: ignore[arg-type]
                        progress=False, solver_seeds=n)


# --- the option ---------------------------------------------------------------------------

def test_solver_seeds_are_checked_per_experiment() -> None:
    assert check_solver_seeds(1, "table2") == 1  # the default applies everywhere
    assert check_solver_seeds(3, "table1") == 3
    assert check_solver_seeds(5, "caution") == 5
    with pytest.raises(BadInputError, match="--solver-seeds must be at least 1, not 0"):
        check_solver_seeds(0, "table1")
    with pytest.raises(BadInputError, match="--solver-seeds applies to table1 and caution only, "
                                            "not table2"):
        check_solver_seeds(3, "table2")


@pytest.mark.parametrize(("argv", "says"), [
    (["bench", "table1", "--solver-seeds", "0"], "--solver-seeds must be at least 1, not 0"),
    (["bench", "cdf", "--solver-seeds", "3"], "--solver-seeds applies to table1 and caution"),
])
def test_a_bad_solver_seeds_is_one_line_exit_2(argv: list[str], says: str,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert says in err and len(err.splitlines()) == 1


def test_a_non_integer_solver_seeds_is_refused_by_the_parser() -> None:
    with pytest.raises(SystemExit) as exc:
        main(["bench", "table1", "--solver-seeds", "three"])
    assert exc.value.code == 2


# --- distinct solves ----------------------------------------------------------------------

def test_solver_seed_0_is_the_benches_default_draw_and_the_others_differ() -> None:
    first = [solver_rng(7, 3, j).random(4) for j in range(4)]
    assert np.array_equal(first[0], np.random.default_rng([7, 3]).random(4))
    for a in range(4):
        for b in range(a + 1, 4):
            assert not np.array_equal(first[a], first[b]), (a, b)
    with pytest.raises(ValueError, match="solver seed must be >= 0"):
        solver_rng(0, 3, -1)


def test_n_solver_seeds_give_n_distinct_solves_of_one_model() -> None:
    reqs = [(i, r, "john") for i in ("coke", "coffee") for r in ("room1", "room2", "room3")]
    n = len(reqs)
    model = build_model(reqs, np.full(n, 1 / n), np.eye(n), SIM_PARAMS)
    solves = [compute_policy(model, solver_rng(0, 3, j), n_points=12, refine_points=0,
                             starts=6, probe_points=0) for j in range(3)]
    again = compute_policy(model, solver_rng(0, 3, 1), n_points=12, refine_points=0, starts=6,
                           probe_points=0)
    assert np.array_equal(again.alpha.alphas, solves[1].alpha.alphas)  # determinism by seed
    for a in range(3):
        for b in range(a + 1, 3):
            sa, sb = solves[a].alpha.alphas, solves[b].alpha.alphas
            assert sa.shape != sb.shape or not np.allclose(sa, sb), (a, b)


# --- the spread ---------------------------------------------------------------------------

def test_spread_is_the_mean_the_sample_sd_and_the_t_interval() -> None:
    s = spread([1.0, 2.0, 3.0])
    assert (s.mean, s.sd, s.n) == (2.0, 1.0, 3)
    # t(.975, 2) = 4.3027: the 95 % interval of a mean of 3 values is +-2.484 sd
    assert s.ci95 == pytest.approx(4.302653 / math.sqrt(3), rel=1e-6)
    assert ci95_factor(5) == pytest.approx(2.776445 / math.sqrt(5), rel=1e-6)
    assert s.text(1) == "2.0 ± 1.0"
    one = spread([4.5])
    assert (one.mean, one.sd, one.ci95, one.n) == (4.5, 0.0, 0.0, 1)
    with pytest.raises(ValueError, match="no values"):
        spread([])


def test_aggregate_matches_cells_by_key_and_keeps_the_first_runs_order() -> None:
    runs = [[{"br": 0.1, "policy": "static", "reward": 10.0},
             {"br": 0.1, "policy": "krr-rl", "reward": 12.0}],
            [{"br": 0.1, "policy": "krr-rl", "reward": 16.0},  # another order
             {"br": 0.1, "policy": "static", "reward": 10.0}]]
    rows = aggregate(runs, ("br", "policy"), ("reward",))
    assert [r["policy"] for r in rows] == ["static", "krr-rl"]
    assert rows[0]["reward"] == 10.0 and rows[0]["reward_sd"] == 0.0
    assert rows[1]["reward"] == 14.0
    assert rows[1]["reward_sd"] == pytest.approx(math.sqrt(8.0))
    assert rows[1]["reward_ci95"] == pytest.approx(12.706205 * 2.0, rel=1e-6)


# --- the benches' aggregation, their solves faked -----------------------------------------

def _fake_solve(solver_seed: int) -> table1.Solve:
    """Rows whose reward gain at br 0.1 is 1, 2, 3 for solver seeds 0, 1, 2."""
    rows: list[dict[str, Any]] = []
    rewards = {}
    for br in table1.BLOCKING_RATES:
        gain = 1.0 + solver_seed if br == 0.1 else 20.0
        qa = 21.0 - (0.5 if solver_seed == 2 else -0.5) if br == 0.1 else 21.0 + br
        rows.append({"br": br, "policy": "static", "reward": 100.0, "fulfilled": 0.8,
                     "qa_cost": 21.0, "qa_se": 0.05, "identified": 0.86, "nav_reward": 50.0,
                     "questions": 14.0})
        rows.append({"br": br, "policy": "krr-rl", "reward": 100.0 + gain, "fulfilled": 0.9,
                     "qa_cost": qa, "qa_se": 0.05, "identified": 0.87, "nav_reward": 52.0,
                     "questions": 13.0, "p_value": 0.01 * (1 + solver_seed),
                     "learn_episodes": 300, "refreshes": 2, "forgotten": 1,
                     "learn_ended": "converged"})
        rewards[br] = (np.full(5, 100.0) + np.arange(5), np.full(5, 100.0 + gain) + np.arange(5))
    return table1.Solve(rows, rewards, {"fake"})


@pytest.fixture
def table1_solves(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """Table 1's solves faked (`_fake_solve`); the solver seeds they were asked for."""
    seen: list[int] = []

    def fake(ctx: BenchContext, solver_seed: int = 0) -> table1.Solve:
        seen.append(solver_seed)
        return _fake_solve(solver_seed)

    monkeypatch.setattr(table1, "solve_and_deliver", fake)
    return seen


def test_table1_over_solver_seeds_reports_mean_sd_gain_and_claims_per_seed(
        tmp_path: Path, table1_solves: list[int]) -> None:
    seen = table1_solves
    result = table1.run(_ctx(tmp_path, 3))
    assert seen == [0, 1, 2]
    krr = next(r for r in result.rows if r["br"] == 0.1 and r["policy"] == "krr-rl")
    assert krr["gain"] == pytest.approx(2.0) and krr["gain_sd"] == pytest.approx(1.0)
    assert krr["reward"] == pytest.approx(102.0) and krr["reward_sd"] == pytest.approx(1.0)
    assert krr["p_max"] == pytest.approx(0.03)
    assert (krr["learn_episodes"], krr["refreshes"]) == (300, 2)
    per = result.extra["per_solver_seed"]
    assert [p["solver_seed"] for p in per] == [0, 1, 2]
    # solver seed 2 asks less than static at br 0.1, seeds 0 and 1 ask more
    assert [p["claims"]["asks less at br 0.1"] for p in per] == [False, False, True]
    assert result.extra["claims"]["asks less at br 0.1"] is False
    assert "asks less at br 0.1: 1 of 3" in " ".join(result.notes)
    assert result.extra["solver_seeds"] == [0, 1, 2]


def test_table1_with_one_solver_seed_is_the_single_solve(
        tmp_path: Path, table1_solves: list[int]) -> None:
    seen = table1_solves
    result = table1.run(_ctx(tmp_path, 1))
    assert seen == [0]
    assert "per_solver_seed" not in result.extra
    assert list(result.columns or ()) == list(table1.COLUMNS)


def test_caution_over_solver_seeds_counts_the_seeds_each_claim_holds_at(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def fake(ctx: BenchContext, solver_seed: int = 0) -> list[dict[str, Any]]:
        # rising with br; at 0.1 below the 0.3 point except with solver seed 1
        qa = {br: 20.0 + br for br in caution.MODEL_RATES}
        qa[0.1] = 20.5 if solver_seed == 1 else 20.1
        return [{"model_br": br, "qa_cost": qa[br], "qa_se": 0.06, "identified": 0.86,
                 "identified_se": 0.004, "questions": 14.0, "td_correct": 0.9}
                for br in caution.MODEL_RATES]

    monkeypatch.setattr(caution, "curve", fake)
    result = caution.run(_ctx(tmp_path, 3))
    at01 = next(r for r in result.rows if r["model_br"] == 0.1)
    assert at01["qa_cost"] == pytest.approx((20.1 + 20.5 + 20.1) / 3)
    assert at01["qa_cost_sd"] == pytest.approx(spread([20.1, 20.5, 20.1]).sd)
    asks = next(c for c in result.extra["claims"] if c["claim"] == "KRR-RL asks less than "
                "static at br 0.1")
    assert (asks["holds"], asks["held_at"]) == (False, 2)
    assert "no (2 of 3)" in " ".join(result.notes)
    assert (tmp_path / "caution.png").exists()

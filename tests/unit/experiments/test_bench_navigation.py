"""`bench navigation` end to end on short runs: rows, curves, plot and the convergence rule."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from assistant.settings import CommonSettings
from experiments import navigation as nav_bench
from experiments.common import BenchContext, write_outputs
from sim_world.office_map import default_map_path, load_map


def _ctx(tmp_path: Path, trials: int = 4, extraction: tuple[str, ...] = ("kb",)
         ) -> BenchContext:
    settings = CommonSettings(map_path=None, kb_paths=(), state_dir=tmp_path / "state", seed=3,
                              json=False)
    return BenchContext(settings=settings, trials=trials, out_dir=tmp_path, progress=False,
                        extraction=extraction)


def test_smoothing_and_convergence_rule() -> None:
    x = np.array([0.0, 0.0, 1.0, 1.0, 1.0])
    np.testing.assert_allclose(nav_bench.smooth(x, 2), [0.0, 0.0, 0.5, 1.0, 1.0])
    s = np.array([0.1, 0.95, 0.5, 0.92, 0.97, 0.96])
    assert nav_bench.episodes_to_converge(s, 0.9) == 4  # the dip at episode 3 resets it
    assert nav_bench.episodes_to_converge(np.array([0.1, 0.2]), 0.9) is None
    assert nav_bench.episodes_to_converge(np.array([0.95, 0.99]), 0.9) == 1


def test_short_run_writes_rows_curves_and_plot(tmp_path: Path) -> None:
    ctx = _ctx(tmp_path, extraction=("kb", "counts"))
    office = load_map(default_map_path("small"))
    grid = nav_bench.Grid("30x30", office, horizon=200, source_episodes=6, episodes=6)
    result = nav_bench.run_grids(ctx, [grid])
    assert [(r["grid"], r["extraction"]) for r in result.rows] == [
        ("30x30", "none"), ("30x30", "kb"), ("30x30", "counts")]
    share = {r["extraction"]: r["known_at_start"] for r in result.rows}
    # the knowledge base knows whole areas, the copied counts only the cells tried
    assert share["none"] == 0.0 and share["kb"] > share["counts"] > 0.0
    for row in result.rows:
        assert 0.0 <= row["final_success_rate"] <= 1.0
        assert 0.0 < row["optimal_success"] <= 1.0
        assert row["episodes_to_converge"] is None or 1 <= row["episodes_to_converge"] <= 6
    curves = result.extra["curves"]["30x30"]
    assert all(len(curves[f"{m}_smoothed"]) == 6 for m in ("none", "kb", "counts"))
    assert result.plots[0].exists() and result.plots[0].suffix == ".png"
    json_path, md_path, text = write_outputs("navigation", ctx, result, wall_s=1.0)
    doc = json.loads(json_path.read_text())
    assert doc["experiment"] == "navigation" and doc["trials"] == 4 and doc["seed"] == 3
    assert {"grid", "extraction", "episodes_to_converge", "final_success_rate"} <= set(
        doc["rows"][0])
    assert doc["paper"][0]["claim"].startswith("with extraction")
    assert "| 30x30 |" in md_path.read_text() and "faster" in text


@pytest.mark.slow
def test_extraction_helps_early_on_the_small_grid(tmp_path: Path) -> None:
    # with the shop-room1 model the first target episodes already succeed sometimes; from
    # scratch R-Max is still exploring the shop (a direction check, not a timing one)
    ctx = _ctx(tmp_path, trials=8)
    office = load_map(default_map_path("small"))
    grid = nav_bench.Grid("30x30", office, horizon=200, source_episodes=40, episodes=15)
    result = nav_bench.run_grids(ctx, [grid])
    curves = result.extra["curves"]["30x30"]
    assert sum(curves["kb_success"]) > sum(curves["none_success"])


def test_extraction_option_names_its_ways() -> None:
    from bus.errors import BadInputError
    from experiments.command import parse_extraction

    assert parse_extraction("kb") == ("kb",)
    assert parse_extraction("kb,counts,none") == ("kb", "counts")
    assert parse_extraction("none") == ()
    with pytest.raises(BadInputError, match="--extraction: 'copy' is not one of kb, counts"):
        parse_extraction("kb,copy")


def test_the_baseline_alone_runs(tmp_path: Path) -> None:
    ctx = _ctx(tmp_path, trials=2, extraction=())
    office = load_map(default_map_path("small"))
    grid = nav_bench.Grid("30x30", office, horizon=200, source_episodes=3, episodes=3)
    result = nav_bench.run_grids(ctx, [grid])
    assert [r["extraction"] for r in result.rows] == ["none"]

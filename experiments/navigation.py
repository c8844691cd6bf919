"""`bench navigation`: learning shop-room2 with and without the shop-room1 world model (Figure 5).

For each grid (30x30 with 200 steps per episode, 50x50 with 300) and each trial, R-Max first
learns the source task shop -> room1; its counts (the learned partial world model) are then
*extracted* into a fresh R-Max agent for the target task shop -> room2, which is compared with
an agent that starts from nothing. All trials of a curve run as one numpy batch (`RMaxAgent`
with ``n = trials`` against `GridSimulator.step_batch`). Curves are the success rate per episode
(goal reached within the step limit) averaged over trials and smoothed with a trailing window of
10 episodes, as in the paper.

Convergence criterion (the paper states none): with ``target = 0.9 * max(final_with,
final_without)``, where ``final`` is a curve's mean success over its last 10 episodes,
`episodes_to_converge` is the first episode from which the smoothed curve never drops below
``target`` again (None if it never gets there). Both curves of a grid share the target, so a
curve that plateaus lower does not look converged early.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from experiments.common import BenchContext, BenchResult, progress
from nav.mdp import GridMDP, success_probability, value_iteration
from nav.outcomes import GridGeometry
from nav.rmax import Refresh, RMaxAgent, RMaxConfig
from sim_world.grid_sim import GridSimulator, outcome_table
from sim_world.office_map import OfficeMap, default_map_path, load_map

NAME = "navigation"
SUMMARY = "R-Max shop->room2 learning curves with vs without extracting shop->room1 (Figure 5)"
DEFAULT_TRIALS = 100

SOURCE, TARGET = "room1", "room2"
FACTORS = {"time": "noon"}
"""Exogenous factor values of every episode (fixed: this experiment is about extraction)."""
SMOOTH = 10
FINAL_WINDOW = 10
CONVERGED_SHARE = 0.9

CONFIG = RMaxConfig(m_known=3, replan_every=50, max_sweeps=5, gamma=0.99, tol=1e-2,
                    refresh=Refresh(drift_threshold=None))
"""Plain R-Max (the world does not change here): M = 3, policy recomputed every E = 50 steps
with at most 5 warm-started sweeps per plan (continued at the next plan until converged)."""

PAPER: list[dict[str, Any]] = [
    {"grid": "30x30", "extraction": True, "episodes_to_converge": None,
     "final_success_rate": None,
     "claim": "with extraction the robot learns faster than without (no numbers given)"},
    {"grid": "50x50", "extraction": True, "episodes_to_converge": None,
     "final_success_rate": None,
     "claim": "the improvement is more significant in the larger domain (no numbers given)"},
]
COLUMNS = ("grid", "extraction", "episodes_to_converge", "final_success_rate", "final_return",
           "optimal_success", "source_success", "episodes", "horizon")


@dataclass(frozen=True, slots=True)
class Grid:
    """One map of the experiment."""

    label: str
    """"30x30" or "50x50" (the `grid` field of the rows)."""
    office: OfficeMap
    horizon: int
    """Step limit of an episode."""
    source_episodes: int
    episodes: int
    """Episodes of each target curve."""


@dataclass(frozen=True, slots=True)
class Curve:
    """Per-episode means over trials of one learning run."""

    success: np.ndarray
    reward: np.ndarray
    steps: np.ndarray

    def smoothed(self) -> np.ndarray:
        """The success curve averaged over a trailing window of `SMOOTH` episodes."""
        return smooth(self.success, SMOOTH)


def smooth(x: np.ndarray, window: int) -> np.ndarray:
    """Trailing moving average (the first points average what exists so far)."""
    c = np.cumsum(np.insert(np.asarray(x, dtype=np.float64), 0, 0.0))
    idx = np.arange(1, len(x) + 1)
    lo = np.maximum(idx - window, 0)
    return np.asarray((c[idx] - c[lo]) / (idx - lo))


def episodes_to_converge(smoothed: np.ndarray, target: float) -> int | None:
    """First (1-based) episode from which `smoothed` stays at or above `target`."""
    below = np.nonzero(smoothed < target)[0]
    if len(below) == 0:
        return 1
    first = int(below[-1]) + 1
    return first + 1 if first < len(smoothed) else None


def grids(ctx: BenchContext) -> list[Grid]:
    """The paper's two grids, or the one map given with --map."""
    if ctx.settings.map_path is not None:
        office = load_map(ctx.settings.map_path)
        big = max(office.width, office.height) > 30
        return [Grid(f"{office.width}x{office.height}", office, 300 if big else 200,
                     150 if big else 100, 300 if big else 150)]
    return [
        Grid("30x30", load_map(default_map_path("small")), 200, 100, 150),
        Grid("50x50", load_map(default_map_path("large")), 300, 150, 300),
    ]


def learn(ctx: BenchContext, office: OfficeMap, goal: str, episodes: int, horizon: int,
          seed: tuple[int, ...], desc: str, prior: np.ndarray | None = None
          ) -> tuple[Curve, RMaxAgent]:
    """Run `episodes` R-Max episodes shop -> goal in `ctx.trials` parallel trials."""
    sim = GridSimulator(office, FACTORS, np.random.default_rng([ctx.settings.seed, *seed]),
                        max_steps=horizon, step_cost=CONFIG.step_cost, rmax=CONFIG.rmax)
    agent = RMaxAgent(office.free, office.region(goal).anchor, CONFIG, n=ctx.trials,
                      prior_counts=prior)
    succ, rew, steps = (np.zeros(episodes) for _ in range(3))
    for e in progress(ctx, range(episodes), desc, episodes):
        s, n, r = agent.run_batch_episode(sim, office.shop.anchor)
        succ[e], steps[e], rew[e] = s.mean(), n.mean(), r.mean()
    return Curve(succ, rew, steps), agent


def optimal_success(office: OfficeMap, goal: str, horizon: int) -> float:
    """P^N of the optimal policy of the true dynamics (simulator truth, for reference only)."""
    geo = GridGeometry.from_free(office.free)
    table = outcome_table(office, FACTORS)[geo.cells[:, 1], geo.cells[:, 0]]
    mdp = GridMDP.from_outcomes(geo, table, goal=office.region(goal).anchor,
                                step_cost=CONFIG.step_cost, rmax=CONFIG.rmax)
    _, pi = value_iteration(mdp, gamma=CONFIG.gamma, tol=1e-6)
    return success_probability(mdp, pi, office.shop.anchor, office.region(goal).anchor, horizon)


def run(ctx: BenchContext) -> BenchResult:
    """Run the experiment on both grids and write the plot."""
    return run_grids(ctx, grids(ctx))


def run_grids(ctx: BenchContext, grid_list: list[Grid]) -> BenchResult:
    """Run the experiment on the given grids (tests use short ones)."""
    rows: list[dict[str, Any]] = []
    curves: dict[str, dict[str, Any]] = {}
    for k, grid in enumerate(grid_list):
        office, h = grid.office, grid.horizon
        src, src_agent = learn(ctx, office, SOURCE, grid.source_episodes, h, (k, 0),
                               f"{grid.label} shop-{SOURCE}")
        without, _ = learn(ctx, office, TARGET, grid.episodes, h, (k, 1),
                           f"{grid.label} {TARGET} without")
        with_ext, _ = learn(ctx, office, TARGET, grid.episodes, h, (k, 2),
                            f"{grid.label} {TARGET} with", prior=src_agent.counts)
        finals = {ext: float(c.success[-FINAL_WINDOW:].mean())
                  for ext, c in ((True, with_ext), (False, without))}
        target = CONVERGED_SHARE * max(finals.values())
        best = optimal_success(office, TARGET, h)
        src_final = float(src.success[-FINAL_WINDOW:].mean())
        for ext, c in ((False, without), (True, with_ext)):
            rows.append({
                "grid": grid.label, "extraction": ext,
                "episodes_to_converge": episodes_to_converge(c.smoothed(), target),
                "final_success_rate": finals[ext],
                "final_return": float(c.reward[-FINAL_WINDOW:].mean()),
                "optimal_success": best, "source_success": src_final,
                "episodes": grid.episodes, "horizon": h,
                "steps_to_goal_final": float(c.steps[-FINAL_WINDOW:].mean()),
            })
        curves[grid.label] = {
            "horizon": h, "source_episodes": grid.source_episodes,
            "source_success_smoothed": _round(src.smoothed()),
            "without_smoothed": _round(without.smoothed()),
            "with_smoothed": _round(with_ext.smoothed()),
            "without_success": _round(without.success), "with_success": _round(with_ext.success),
            "without_return": _round(without.reward), "with_return": _round(with_ext.reward),
        }
    plot = plot_curves(curves, ctx.out_dir / f"{NAME}.png", ctx.trials)
    return BenchResult(rows=rows, paper=PAPER, columns=COLUMNS, notes=_notes(rows, ctx),
                       plots=[plot], extra={"curves": curves, "config": _config()})


def _round(x: np.ndarray) -> list[float]:
    return [round(float(v), 4) for v in x]


def _config() -> dict[str, Any]:
    return {"m_known": CONFIG.m_known, "replan_every": CONFIG.replan_every,
            "max_sweeps": CONFIG.max_sweeps, "gamma": CONFIG.gamma, "rmax": CONFIG.rmax,
            "step_cost": CONFIG.step_cost, "factors": FACTORS, "smooth": SMOOTH,
            "converged_share": CONVERGED_SHARE, "source": SOURCE, "target": TARGET}


def _notes(rows: list[dict[str, Any]], ctx: BenchContext) -> list[str]:
    by = {(r["grid"], r["extraction"]): r for r in rows}
    lines = []
    saved: dict[str, tuple[int, float]] = {}
    for grid in dict.fromkeys(r["grid"] for r in rows):
        a, b = by[(grid, False)]["episodes_to_converge"], by[(grid, True)]["episodes_to_converge"]
        if a is not None and b is not None:
            saved[grid] = (a - b, a / max(b, 1))
            lines.append(f"{grid}: extraction converges in {b} episodes instead of {a} "
                         f"({a - b:+d} episodes saved, {a / max(b, 1):.2f}x faster).")
        else:
            lines.append(f"{grid}: without {a}, with {b} episodes to converge (None: not "
                         "within the episodes run).")
    if {"30x30", "50x50"} <= saved.keys():
        (ds, rs), (dl, rl) = saved["30x30"], saved["50x50"]
        lines.append(f"Larger grid: {dl} vs {ds} episodes saved (absolute gain "
                     f"{'larger' if dl > ds else 'not larger'}), speed-up {rl:.2f}x vs "
                     f"{rs:.2f}x (relative gain {'larger' if rl > rs else 'not larger'}).")
    return [
        "Paper (Figure 5, 1000 trials per point, no numbers): with extraction the robot learns "
        "faster in shop-room2, and more so on the larger grid.",
        " ".join(lines),
        f"Ours: {ctx.trials} trials per curve, source shop-{SOURCE} then target shop-{TARGET}, "
        f"time={FACTORS['time']}, plain R-Max with M={CONFIG.m_known}, E={CONFIG.replan_every},"
        f" optimism = Rmax = {CONFIG.rmax:g} (the episodic maximum). Converged: the smoothed "
        f"success (window {SMOOTH}) stays at or above {CONVERGED_SHARE:g} x the better curve's "
        f"final success (mean of the last {FINAL_WINDOW} episodes). optimal_success is P^N of "
        "the optimal policy of the true dynamics within the step limit.",
    ]


def plot_curves(curves: dict[str, dict[str, Any]], path: Path, trials: int) -> Path:
    """Figure 5: smoothed success per episode, without (solid) and with extraction (dashed)."""
    fig = Figure(figsize=(5.0 * len(curves), 3.6), dpi=110)
    axes = fig.subplots(1, len(curves), squeeze=False)[0]
    for ax, (label, c) in zip(axes, curves.items(), strict=True):
        x = np.arange(1, len(c["without_smoothed"]) + 1)
        ax.plot(x, c["without_smoothed"], "-", color="tab:blue", label="without extraction")
        ax.plot(x, c["with_smoothed"], "--", color="tab:red", label="with extraction (KRR-RL)")
        ax.set_title(f"shop-{TARGET}, {label} grid ({c['horizon']} steps)")
        ax.set_xlabel("episode")
        ax.set_ylabel(f"success rate ({trials} trials, window {SMOOTH})")
        ax.set_ylim(0.0, 1.0)
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path

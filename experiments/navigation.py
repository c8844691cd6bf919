"""`bench navigation`: learning shop-room2 with and without the shop-room1 world model (Figure 5).

For each grid (30x30 with 200 steps per episode, 50x50 with 300) and each trial, R-Max first
learns the source task shop -> room1; what it learned then reaches a fresh R-Max agent for the
target task shop -> room2, which is compared with an agent that starts from nothing (`none`).
`kb` (the default, the paper's way): the source counts are written into a knowledge base as
pr-atoms plus counts, Procedure 2 builds the target's partial world model from it, and the
target agent starts from that model, exploring only what the knowledge base does not know
(`reasoning.extraction`; an area the knowledge base knows is known at every cell). `counts`
(`--extraction counts`, a labelled variant): the source's per-cell counts are copied in, no
reasoning. All trials of a curve run as one numpy batch (`RMaxAgent`
with ``n = trials`` against `GridSimulator.step_batch`). Curves are the success rate per episode
(goal reached within the step limit) averaged over trials and smoothed with a trailing window of
10 episodes, as in the paper.

Convergence criterion (the paper states none): with ``target = 0.9 * max(final)`` over the
grid's curves, where ``final`` is a curve's mean success over its last 10 episodes,
`episodes_to_converge` is the first episode from which the smoothed curve never drops below
``target`` less two standard errors of a smoothed point (`noise_band`) again (None if it never
gets there). The curves of a grid share the target, so a curve that plateaus lower does not
look converged early; the noise band keeps a curve that is flat from its first episodes (the
knowledge base's) from looking unconverged because one late window dipped by chance.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from experiments.common import BenchContext, BenchResult, progress
from nav.mdp import GridMDP, success_probability, value_iteration
from nav.outcomes import GridGeometry
from nav.rmax import Refresh, RMaxAgent, RMaxConfig
from reasoning.extraction import learned_from_counts, partial_model
from reasoning.kb import KnowledgeBase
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
NOISE_SE = 2.0
"""Standard errors a converged curve may dip below its target by chance (`noise_band`)."""

CONFIG = RMaxConfig(m_known=3, replan_every=50, max_sweeps=5, gamma=0.99, tol=1e-2,
                    refresh=Refresh(drift_threshold=None))
"""Plain R-Max (the world does not change here): M = 3, policy recomputed every E = 50 steps
with at most 5 warm-started sweeps per plan (continued at the next plan until converged)."""

PAPER: list[dict[str, Any]] = [
    {"grid": "30x30", "extraction": "kb", "episodes_to_converge": None,
     "final_success_rate": None,
     "claim": "with extraction the robot learns faster than without (no numbers given)"},
    {"grid": "50x50", "extraction": "kb", "episodes_to_converge": None,
     "final_success_rate": None,
     "claim": "the improvement is more significant in the larger domain (no numbers given)"},
]
COLUMNS = ("grid", "extraction", "episodes_to_converge", "final_success_rate", "final_return",
           "known_at_start", "optimal_success", "source_success", "episodes", "horizon")
SEED_OF = {"none": 1, "counts": 2, "kb": 3}
"""Random stream of each target curve (per grid)."""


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


def episodes_to_converge(smoothed: np.ndarray, target: float, tolerance: float = 0.0
                         ) -> int | None:
    """First (1-based) episode from which `smoothed` stays at or above `target - tolerance`."""
    below = np.nonzero(smoothed < target - tolerance)[0]
    if len(below) == 0:
        return 1
    first = int(below[-1]) + 1
    return first + 1 if first < len(smoothed) else None


def noise_band(target: float, trials: int) -> float:
    """Two standard errors of one smoothed point at success rate `target` (`NOISE_SE`).

    A smoothed point averages `SMOOTH` episodes of `trials` trials each, so by chance it lies
    about sqrt(p (1 - p) / (trials * SMOOTH)) from the curve's level; a converged curve that
    dips by less is not unconverged.
    """
    p = min(max(target, 0.0), 1.0)
    return float(NOISE_SE * np.sqrt(p * (1.0 - p) / (max(trials, 1) * SMOOTH)))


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


def kb_priors(office: OfficeMap, source: RMaxAgent) -> np.ndarray:
    """Each source trial's counts -> its own knowledge base -> Procedure 2 -> starting counts.

    `reasoning.extraction`: the trial's counts become pr-atoms plus counts in a fresh knowledge
    base (a temporary state directory), plingo reasons the partial world model of the target
    task from them, and its known pairs give the target agent's counts, int32 [n, S, A, O].
    """
    condition = tuple(sorted(FACTORS.items()))
    counts = source.counts
    priors = np.zeros_like(counts)
    for i in range(source.n):
        with tempfile.TemporaryDirectory(prefix="krr-nav-extract-") as tmp:
            kb = KnowledgeBase.load(office, (), Path(tmp))
            kb.update(learned_from_counts(office, {condition: counts[i]}, CONFIG.m_known))
            priors[i] = partial_model(kb, condition, CONFIG.m_known).prior_counts()
    return priors


def run_grids(ctx: BenchContext, grid_list: list[Grid]) -> BenchResult:
    """Run the experiment on the given grids (tests use short ones)."""
    methods = ("none", *ctx.extraction)
    rows: list[dict[str, Any]] = []
    curves: dict[str, dict[str, Any]] = {}
    known: dict[str, dict[str, float]] = {}
    for k, grid in enumerate(grid_list):
        office, h = grid.office, grid.horizon
        src, src_agent = learn(ctx, office, SOURCE, grid.source_episodes, h, (k, 0),
                               f"{grid.label} shop-{SOURCE}")
        priors: dict[str, np.ndarray | None] = {"none": None}
        if "counts" in methods:
            priors["counts"] = src_agent.counts
        if "kb" in methods:
            priors["kb"] = kb_priors(office, src_agent)
        known[grid.label] = {m: (0.0 if p is None else float(
            (p.sum(-1) >= CONFIG.m_known).mean())) for m, p in priors.items()}
        run_of: dict[str, Curve] = {}
        for m in methods:
            run_of[m], _ = learn(ctx, office, TARGET, grid.episodes, h, (k, SEED_OF[m]),
                                 f"{grid.label} {TARGET} {m}", prior=priors[m])
        finals = {m: float(c.success[-FINAL_WINDOW:].mean()) for m, c in run_of.items()}
        target = CONVERGED_SHARE * max(finals.values())
        band = noise_band(target, ctx.trials)
        best = optimal_success(office, TARGET, h)
        src_final = float(src.success[-FINAL_WINDOW:].mean())
        for m, c in run_of.items():
            rows.append({
                "grid": grid.label, "extraction": m,
                "episodes_to_converge": episodes_to_converge(c.smoothed(), target, band),
                "final_success_rate": finals[m],
                "final_return": float(c.reward[-FINAL_WINDOW:].mean()),
                "optimal_success": best, "source_success": src_final,
                "known_at_start": known[grid.label][m],
                "episodes": grid.episodes, "horizon": h,
                "steps_to_goal_final": float(c.steps[-FINAL_WINDOW:].mean()),
            })
        curves[grid.label] = {
            "horizon": h, "source_episodes": grid.source_episodes,
            "source_success_smoothed": _round(src.smoothed()),
            **{f"{m}_smoothed": _round(c.smoothed()) for m, c in run_of.items()},
            **{f"{m}_success": _round(c.success) for m, c in run_of.items()},
            **{f"{m}_return": _round(c.reward) for m, c in run_of.items()},
        }
    plot = plot_curves(curves, ctx.out_dir / f"{NAME}.png", ctx.trials, methods)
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
    saved: dict[tuple[str, str], tuple[int, float]] = {}
    for grid in dict.fromkeys(r["grid"] for r in rows):
        a = by[(grid, "none")]["episodes_to_converge"]
        for m in ctx.extraction:
            b = by[(grid, m)]["episodes_to_converge"]
            if a is not None and b is not None:
                saved[(grid, m)] = (a - b, a / max(b, 1))
                lines.append(f"{grid}, {m}: converges in {b} episodes instead of {a} "
                             f"({a - b:+d} episodes saved, {a / max(b, 1):.2f}x faster).")
            else:
                lines.append(f"{grid}, {m}: none {a}, {m} {b} episodes to converge (None: not "
                             "within the episodes run).")
    for m in ctx.extraction:
        if ("30x30", m) in saved and ("50x50", m) in saved:
            (ds, rs), (dl, rl) = saved[("30x30", m)], saved[("50x50", m)]
            lines.append(f"Larger grid, {m}: {dl} vs {ds} episodes saved (absolute gain "
                         f"{'larger' if dl > ds else 'not larger'}), speed-up {rl:.2f}x vs "
                         f"{rs:.2f}x (relative gain {'larger' if rl > rs else 'not larger'}).")
    return [
        "Paper (Figure 5, 1000 trials per point, no numbers): with extraction the robot learns "
        "faster in shop-room2, and more so on the larger grid.",
        " ".join(lines),
        "Extraction: **kb** = the shop-room1 counts written into a knowledge base (pr-atoms per "
        "area, move and time), Procedure 2 (plingo) builds the shop-room2 partial model, and "
        "every pair whose area the knowledge base knows starts known (`reasoning.extraction`); "
        "**counts** = the shop-room1 per-cell counts copied into the new agent (no reasoning); "
        "**none** = R-Max from nothing. known_at_start: share of (cell, move) pairs known at "
        "the first target episode.",
        f"Ours: {ctx.trials} trials per curve, source shop-{SOURCE} then target shop-{TARGET}, "
        f"time={FACTORS['time']}, plain R-Max with M={CONFIG.m_known}, E={CONFIG.replan_every},"
        f" optimism = Rmax = {CONFIG.rmax:g} (the episodic maximum). Converged: the smoothed "
        f"success (window {SMOOTH}) stays at or above {CONVERGED_SHARE:g} x the best curve's "
        f"final success (mean of the last {FINAL_WINDOW} episodes) less {NOISE_SE:g} standard "
        "errors of a smoothed point. optimal_success is P^N of "
        "the optimal policy of the true dynamics within the step limit.",
    ]


STYLE_OF = {"none": ("-", "tab:blue", "without extraction"),
            "counts": (":", "tab:green", "counts copied"),
            "kb": ("--", "tab:red", "through the knowledge base (KRR-RL)")}


def plot_curves(curves: dict[str, dict[str, Any]], path: Path, trials: int,
                methods: tuple[str, ...] = ("none", "kb")) -> Path:
    """Figure 5: smoothed success per episode, one line per extraction method."""
    fig = Figure(figsize=(5.0 * len(curves), 3.6), dpi=110)
    axes = fig.subplots(1, len(curves), squeeze=False)[0]
    for ax, (label, c) in zip(axes, curves.items(), strict=True):
        for m in methods:
            x = np.arange(1, len(c[f"{m}_smoothed"]) + 1)
            style, color, name = STYLE_OF[m]
            ax.plot(x, c[f"{m}_smoothed"], style, color=color, label=name)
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

"""`bench adaptive`: adaptive control in new circumstances (the paper's last experiment).

Three conditions (times of day) with decreasing navigation success. The office is the map's
plus one blocking area, ba5, over the lower corridor (the short way from the shop to room5);
the time factor affects ba5 and the long way round (the elevator lobby, ba1, ba2). What the
conditions change in the simulated world is the walkers' blocking rate (`CONDITIONS`): in the
morning the lower corridor is clear, at noon it is jammed, in the afternoon it is jammed and the
long way is busy too. The blocking areas every route crosses (ba4 at the shop's door, ba3 at
room5's) are set to 0.1 in every condition.

1. Learning: for each condition, the robot practises shop<->room5 with R-Max (Procedure 1) and
   the learned counts go to the knowledge base as pr-atoms conditioned on the time.
2. Evaluation: in each trial two of the three conditions are drawn, and the world is in one of
   them (uniformly); the robot knows only the pair. The baseline, without reasoning, picks one of
   the two per-condition policies at random (each the optimal policy of the task MDP built from
   one condition's learned model). KRR-RL reasons the merged model for "time is A or B"
   (Procedure 2: plingo's mixture over the time given the evidence) and plans on it. Both run
   shop->room5 in the grid simulator of the true condition, 200 steps at most.

Rows: policy, success_rate, cost_mean (cost = moves made, a failed episode included up to its
end: trapped or cut off at 200). Paper: 26.8% vs 83.8% success.
"""

from __future__ import annotations

import dataclasses
import itertools
import tempfile
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from bus.errors import BadInputError
from experiments.common import BenchContext, BenchResult, progress, pyplot, save_figure
from nav.mdp import GridMDP, TaskObjective, success_probability
from reasoning.construction import geometry
from reasoning.kb import KnowledgeBase
from reasoning.learning import EnvFactory, IdleLearner, LearnConfig, Task
from reasoning.protocols import KnowledgeSource
from sim_world.grid_sim import GridSimulator, outcome_table
from sim_world.map_model import SHOP
from sim_world.office_map import OfficeMap, default_map_path, load_map, parse_map

NAME = "adaptive"
SUMMARY = "baseline (random one of two learned policies) vs KRR-RL (merged model): success, cost"
DEFAULT_TRIALS = 1000

TIMES: tuple[str, ...] = ("morning", "noon", "afternoon")
AFFECTED: tuple[str, ...] = ("ba1", "ba2", "ba5", "elevator")
LOWER_CORRIDOR: list[int] = [11, 10, 21, 12]
"""Cells of ba5 (the default office's lower corridor between ba4 and ba3)."""
CONDITIONS: dict[str, dict[str, float]] = {
    "morning": {"ba5": 0.0, "ba1": 0.1, "ba2": 0.1, "ba3": 0.1, "ba4": 0.1},
    "noon": {"ba5": 0.9, "ba1": 0.1, "ba2": 0.1, "ba3": 0.1, "ba4": 0.1},
    "afternoon": {"ba5": 0.9, "ba1": 0.4, "ba2": 0.4, "ba3": 0.1, "ba4": 0.1},
}
"""Blocking rate per blocking area in each condition (simulator truth)."""
START, GOAL = SHOP, "room5"
HORIZON = 200
LEARN_EPISODES = 300
"""Learning episodes per condition."""
PATIENCE = 10
"""A task has converged when none of its last PATIENCE episodes made a pair known."""

PAPER: list[dict[str, Any]] = [
    {"policy": "baseline", "success_rate": 0.268},
    {"policy": "krr-rl", "success_rate": 0.838},
]


def experiment_office(path: Path | None) -> OfficeMap:
    """The office plus ba5, with the time factor affecting the two routes (what the robot knows).

    Raises:
        BadInputError: the map lacks the areas the experiment changes.
    """
    source = default_map_path("small") if path is None else Path(path)
    office = load_map(source)  # validates the file first
    needed = [a for a in ("ba1", "ba2", "ba3", "ba4", "elevator") if a not in office.areas]
    if needed or GOAL not in office.rooms:
        raise BadInputError(f"bench adaptive needs areas ba1..ba4, elevator and {GOAL} on the "
                            f"map ({office.name} lacks {', '.join(needed) or GOAL})")
    doc = tomllib.loads(source.read_text(encoding="utf-8"))
    doc["name"] = f"{office.name}-adaptive"
    doc["blocking_areas"] = [*doc["blocking_areas"], {
        "name": "ba5", "rects": [LOWER_CORRIDOR], "walkers": 2, "blocking_rate": 0.0}]
    doc["factors"] = [{"name": "time", "values": list(TIMES), "affects": list(AFFECTED)}]
    return parse_map(doc, source=source)


def world(office: OfficeMap, condition: str) -> OfficeMap:
    """The simulated world of one condition (blocking rates changed; simulator truth)."""
    rates = CONDITIONS[condition]
    bas = tuple(dataclasses.replace(ba, blocking_rate=rates.get(ba.name, ba.blocking_rate))
                for ba in office.blocking_areas)
    return dataclasses.replace(office, blocking_areas=bas)


def _policy(kb: KnowledgeSource, times: list[str], goal: tuple[int, int]) -> np.ndarray:
    mdp: GridMDP = kb.navigation_model({"time": times}).with_goal(goal)
    return TaskObjective().policy(mdp)  # the navigation task's own reward, what this scores


def _run(office: OfficeMap, condition: str, policy: np.ndarray, n: int,
         rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Run `n` episodes of a fixed policy in the true world of `condition` (batched)."""
    if n == 0:
        return np.zeros(0, dtype=bool), np.zeros(0)
    sim = GridSimulator(world(office, condition), {"time": condition}, rng, max_steps=HORIZON)
    g = geometry(office)
    goal = np.array(office.region(GOAL).anchor)
    cells = sim.reset_batch(office.region(START).anchor, tuple(goal), n)
    active = np.ones(n, dtype=bool)
    success = np.zeros(n, dtype=bool)
    cost = np.zeros(n)
    for _ in range(HORIZON + 1):
        if not active.any():
            break
        states = g.states(cells)
        actions = np.where(active, policy[np.maximum(states, 0)], 0)
        res = sim.step_batch(actions)
        cost += active
        cells = res.cells
        success |= active & res.terminated & (cells == goal).all(axis=1)
        active &= ~(res.terminated | res.truncated)
    return success, cost


def run(ctx: BenchContext) -> BenchResult:
    """Learn per condition, then compare the baseline and KRR-RL over `ctx.trials` trials."""
    office = experiment_office(ctx.settings.map_path)
    rng = np.random.default_rng(ctx.settings.seed)
    goal = office.region(GOAL).anchor
    with tempfile.TemporaryDirectory(prefix="krr-adaptive-") as state:
        kb = KnowledgeBase.load(office, ctx.settings.kb_paths, Path(state))
        for t in progress(ctx, TIMES, "learning per setting"):
            tasks = [Task(START, GOAL, (("time", t),)), Task(GOAL, START, (("time", t),))]
            learner = IdleLearner(kb, rng, LearnConfig(episodes=LEARN_EPISODES, horizon=HORIZON,
                                                       patience=PATIENCE),
                                  tasks=tasks, env_factory=_env_factory(office, t))
            learner.run()
        single = {t: _policy(kb, [t], goal) for t in TIMES}
        pairs = list(itertools.combinations(TIMES, 2))
        merged = {p: _policy(kb, list(p), goal) for p in pairs}
        learned = {t: kb.success_rates({"time": [t]}) for t in TIMES}

    pair_idx = rng.integers(len(pairs), size=ctx.trials)
    true_idx = rng.integers(2, size=ctx.trials)
    pick_idx = rng.integers(2, size=ctx.trials)
    results: dict[str, tuple[np.ndarray, np.ndarray]] = {
        "baseline": (np.zeros(ctx.trials, dtype=bool), np.zeros(ctx.trials)),
        "krr-rl": (np.zeros(ctx.trials, dtype=bool), np.zeros(ctx.trials)),
    }
    per_pair: list[dict[str, Any]] = []
    groups = list(itertools.product(range(len(pairs)), range(2)))
    for k, truth in progress(ctx, groups, "evaluating", total=len(groups)):
        pair = pairs[k]
        true_t = pair[truth]
        sel = (pair_idx == k) & (true_idx == truth)
        for pick in range(2):
            chosen = sel & (pick_idx == pick)
            s, c = _run(office, true_t, single[pair[pick]], int(chosen.sum()), rng)
            results["baseline"][0][chosen], results["baseline"][1][chosen] = s, c
        s, c = _run(office, true_t, merged[pair], int(sel.sum()), rng)
        results["krr-rl"][0][sel], results["krr-rl"][1][sel] = s, c
        per_pair.append({
            "pair": " or ".join(pair), "true": true_t, "trials": int(sel.sum()),
            "baseline_success": _mean(results["baseline"][0][sel]),
            "krr_rl_success": _mean(results["krr-rl"][0][sel]),
        })
    exact = _exact(office, single, merged, pairs)
    rows = [{"policy": name, "success_rate": _mean(s), "cost_mean": _mean(c),
             "expected_success": exact[name]}
            for name, (s, c) in results.items()]
    plots = [_boxplot(ctx, results)]
    notes = [
        "expected_success: the exact success probability within the horizon under the true "
        "dynamics (simulator truth, `nav.mdp.success_probability`), averaged uniformly over "
        "pairs, true setting and (baseline) the policy picked; success_rate is the Monte Carlo "
        "estimate of the same.",
        f"Settings (blocking rate per area, the robot is not told): {CONDITIONS}. Task "
        f"{START}->{GOAL}, at most {HORIZON} moves; up to {LEARN_EPISODES} R-Max episodes per "
        "setting (shop<->room5; fewer when the tasks converge first). Cost = moves made "
        "(failed episodes included up to their end).",
        "Learned success rate of an intended move (mean over moves) per setting: "
        + "; ".join(f"{t}: " + ", ".join(
            f"{a} {np.mean([v for (aa, _), v in learned[t].items() if aa == a]):.2f}"
            for a in AFFECTED) for t in TIMES) + ".",
        "Per pair and true setting (success baseline / KRR-RL): " + "; ".join(
            f"{p['pair']} (true {p['true']}, n={p['trials']}): {p['baseline_success']:.2f} / "
            f"{p['krr_rl_success']:.2f}" for p in per_pair) + ".",
        "The paper's world model and settings are not published; ours differ, so only the "
        "direction (KRR-RL above the baseline) is comparable, not the numbers.",
    ]
    return BenchResult(rows=rows, paper=PAPER,
                       columns=("policy", "success_rate", "cost_mean", "expected_success"),
                       notes=notes, plots=plots, extra={"pairs": per_pair})


def _exact(office: OfficeMap, single: dict[str, np.ndarray],
           merged: dict[tuple[str, str], np.ndarray], pairs: list[tuple[str, str]]
           ) -> dict[str, float]:
    g = geometry(office)
    start, goal = office.region(START).anchor, office.region(GOAL).anchor
    truth = {}
    for t in TIMES:
        table = outcome_table(world(office, t), {"time": t})
        truth[t] = GridMDP.from_outcomes(g, table[g.cells[:, 1], g.cells[:, 0]], goal=goal)
    def p(t: str, policy: np.ndarray) -> float:
        return float(success_probability(truth[t], policy, start, goal, HORIZON))
    base = [0.5 * (p(t, single[a]) + p(t, single[b])) for a, b in pairs for t in (a, b)]
    krr = [p(t, merged[(a, b)]) for a, b in pairs for t in (a, b)]
    return {"baseline": float(np.mean(base)), "krr-rl": float(np.mean(krr))}


def _env_factory(office: OfficeMap, condition: str) -> EnvFactory:
    def make(factors: Mapping[str, str], rng: np.random.Generator, horizon: int) -> GridSimulator:
        return GridSimulator(world(office, condition), factors, rng, max_steps=horizon)
    return make


def _mean(x: np.ndarray) -> float:
    return float(np.mean(x)) if len(x) else float("nan")


def _boxplot(ctx: BenchContext, results: dict[str, tuple[np.ndarray, np.ndarray]]) -> Path:
    plt = pyplot()

    fig, ax = plt.subplots(figsize=(4.5, 3.5))
    names = list(results)
    ax.boxplot([results[n][1] for n in names], whis=(0, 100))
    ax.set_xticks(range(1, len(names) + 1), names)
    ax.set_ylabel("navigation cost (moves)")
    ax.set_title("adaptive control in new circumstances")
    fig.tight_layout()
    return save_figure(ctx, fig, f"{NAME}_costs.png", dpi=120)

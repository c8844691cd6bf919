"""`bench cdf`: CDF of dialog completions against QA cost (the paper's appendix figure).

Deliveries to room2 and room4 at br = 0.1 and 0.5, static policy (learned at br = 0.3) vs
KRR-RL (learned at the actual br): the share of dialogs finished within each QA cost.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from experiments.common import (
    BenchContext,
    BenchResult,
    progress,
    pyplot,
    save_figure,
)
from experiments.simulate import run_dialogs
from experiments.table1 import STATIC_BR, knowledge_for, robot_for

NAME = "cdf"
SUMMARY = "CDF of dialog completions vs QA cost (room2, room4; br 0.1, 0.5; static vs KRR-RL)"
DEFAULT_TRIALS = 5_000
ROOMS: tuple[str, ...] = ("room2", "room4")
RATES: tuple[float, ...] = (0.1, 0.5)


def run(ctx: BenchContext) -> BenchResult:
    """Simulate `trials` dialogs per panel and policy; write the 2x2 figure."""
    seed = ctx.settings.seed
    static = robot_for(ctx, knowledge_for(ctx, STATIC_BR), np.random.default_rng([seed, 3]))
    rows: list[dict[str, Any]] = []
    curves: dict[str, dict[str, list[float]]] = {}
    for k, br in enumerate(progress(ctx, RATES, "cdf br", len(RATES))):
        krr = robot_for(ctx, knowledge_for(ctx, br), np.random.default_rng([seed, 10 + k]))
        model = static.policy.model
        for room in ROOMS:
            idx = np.array([i for i, r in enumerate(model.requests) if r[1] == room])
            p = model.prior[idx] / model.prior[idx].sum()
            truth = np.random.default_rng([seed, 50 + k]).choice(idx, size=ctx.trials, p=p)
            for name, robot in (("static", static), ("krr-rl", krr)):
                d = run_dialogs(robot.policy, truth, np.random.default_rng([seed, 60 + k]))
                cost = np.sort(d.qa_cost)
                key = f"br={br:g} {room} {name}"
                curves[key] = {"qa_cost": cost.tolist()[:: max(1, len(cost) // 500)],
                               "cdf": (np.arange(1, len(cost) + 1) / len(cost)).tolist()[
                                   :: max(1, len(cost) // 500)]}
                rows.append({"br": br, "room": room, "policy": name,
                             "qa_mean": float(cost.mean()), "qa_median": float(np.median(cost)),
                             "done_by_qa_10": float((cost <= 10).mean()),
                             "done_by_qa_20": float((cost <= 20).mean()),
                             "identified": float(d.correct.mean())})
    plot = _plot(ctx, curves)
    notes = [
        "QA cost of a dialog = Σ question costs (2.0 general, 1.5 confirming). done_by_qa_X = "
        "share of dialogs that had served by QA cost X (a point of the CDF). The paper's "
        "claims: KRR-RL needs less QA cost than static; a higher br lowers the completion at "
        "a given cost (e.g. 0.8 → 0.6 at cost 20, br 0.1 → 0.5); room4 (near the shop) needs "
        "less than room2.",
    ]
    return BenchResult(rows=rows, notes=notes, plots=[plot], extra={"curves": curves})


def _plot(ctx: BenchContext, curves: dict[str, dict[str, list[float]]]) -> Any:
    plt = pyplot()

    fig, axes = plt.subplots(2, 2, figsize=(9, 7), sharex=True, sharey=True)
    for i, br in enumerate(RATES):
        for j, room in enumerate(ROOMS):
            ax = axes[i][j]
            for name, style in (("static", "-"), ("krr-rl", "--")):
                c = curves[f"br={br:g} {room} {name}"]
                ax.step(c["qa_cost"], c["cdf"], style, where="post", label=name)
            ax.set_title(f"{room}, br = {br:g}")
            ax.grid(alpha=0.3)
            if i == 1:
                ax.set_xlabel("QA cost")
            if j == 0:
                ax.set_ylabel("dialog completions (CDF)")
            ax.legend(loc="lower right")
    fig.tight_layout()
    return save_figure(ctx, fig, "cdf.png")

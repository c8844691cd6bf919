"""`bench caution`: how much the dialog asks, and how often it is right, against the learned br.

Table 1's QA cost and identification rate come from the first dialog of a delivery, which
happens before any navigation and with people whose answers do not depend on the blocking
rate. So both depend only on the robot's model: the static robot's column is this curve at
br 0.3 (its model), KRR-RL's column is the curve at the actual br. This experiment measures the
curve: for every model br it learns the navigation model (as `table1` does), solves the dialog
policy on it (one solver seed for all, so the model is the only difference) and runs the same
dialogs (same true requests, same draws). It then checks the paper's Table 1 claims that are
statements about this curve alone.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from assistant.dialog.policy import sample_requests
from experiments.common import (
    BenchContext,
    BenchResult,
    progress,
    pyplot,
    save_figure,
)
from experiments.simulate import run_dialogs
from experiments.spread import aggregate, solver_rng, spread_note
from experiments.table1 import (
    BLOCKING_RATES,
    STATIC_BR,
    knowledge_for,
    robot_for,
)
from experiments.table1 import PAPER as TABLE1_PAPER

NAME = "caution"
SUMMARY = "QA cost and identification of the dialog against the br its model was learned at"
DEFAULT_TRIALS = 10_000
MODEL_RATES: tuple[float, ...] = (0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8)
"""Blocking rates the robot's model is learned at (they include 0.3 and table1's rates)."""

COLUMNS = ("model_br", "qa_cost", "qa_se", "identified", "identified_se", "questions",
           "td_correct")


def curve(ctx: BenchContext, solver_seed: int = 0) -> list[dict[str, Any]]:
    """The curve's rows with every policy solved with `solver_seed` (`spread.solver_rng`)."""
    seed = ctx.settings.seed
    rows: list[dict[str, Any]] = []
    truth = None
    for br in progress(ctx, MODEL_RATES, "caution model br", len(MODEL_RATES)):
        robot = robot_for(ctx, knowledge_for(ctx, br), solver_rng(seed, 3, solver_seed))
        model = robot.policy.model
        if truth is None:  # the prior does not depend on br: one set of requests for all
            truth = sample_requests(model, ctx.trials, np.random.default_rng([seed, 20]))
        d = run_dialogs(robot.policy, truth, np.random.default_rng([seed, 30]))
        td = robot.knowledge.delivery_success(model.requests)
        rows.append({
            "model_br": br, "qa_cost": float(d.qa_cost.mean()),
            "qa_se": float(d.qa_cost.std(ddof=1) / np.sqrt(d.qa_cost.size)),
            "identified": float(d.correct.mean()),
            "identified_se": _binomial_se(d.correct),
            "questions": float(d.questions.mean()),
            "td_correct": float(np.diag(td) @ model.prior),
        })
    return rows


def run(ctx: BenchContext) -> BenchResult:
    """Learn, solve and run `trials` dialogs for every model br; check the curve's claims.

    With `--solver-seeds N` > 1 the curve is measured once per solver seed 0..N-1 (the
    learning, requests and draws fixed): each row is the mean over the solver seeds with its
    standard deviation (`_sd`; `_ci95` the 95 % interval's half-width), and every claim is
    checked per solver seed.
    """
    n = ctx.solver_seeds
    if n == 1:
        rows = curve(ctx)
        claims = check_claims(rows)
        plot = _plot(ctx, rows)
        return BenchResult(rows=rows, columns=COLUMNS, notes=_notes(claims), plots=[plot],
                           extra={"claims": claims})
    curves = [curve(ctx, j) for j in range(n)]
    rows = aggregate(curves, ("model_br",), SPREAD_KEYS)
    per_seed = [check_claims(c) for c in curves]
    claims = [{**c, "holds": all(p[i]["holds"] for p in per_seed),
               "held_at": sum(p[i]["holds"] for p in per_seed)}
              for i, c in enumerate(check_claims(rows))]
    plot = _plot(ctx, rows)
    return BenchResult(rows=rows, columns=SPREAD_COLUMNS,
                       notes=[_spread_note(n), *_notes(claims, n)], plots=[plot],
                       extra={"claims": claims, "solver_seeds": list(range(n)),
                              "per_solver_seed": [{"solver_seed": j, "rows": c, "claims": p}
                                                  for j, (c, p) in enumerate(
                                                      zip(curves, per_seed, strict=True))]})


SPREAD_KEYS = ("qa_cost", "identified", "questions", "td_correct", "qa_se", "identified_se")
"""The columns `--solver-seeds` averages over the solver seeds."""

SPREAD_COLUMNS = ("model_br", "qa_cost", "qa_cost_sd", "qa_se", "identified", "identified_sd",
                  "identified_se", "questions", "td_correct")


def _spread_note(n: int) -> str:
    return spread_note(n, "each row is the mean over the solver seeds, every solve on the same "
                       "model, requests and draws; `qa_cost_sd`, `identified_sd`: the sample "
                       "standard deviation over the solver seeds", "; `qa_se`, `identified_se`: "
                       "the mean within one solve's dialogs. **measured** below: the means; "
                       "**holds**: with every solver seed, and at how many of them.")


def _binomial_se(x: np.ndarray) -> float:
    p = float(x.mean())
    return float(np.sqrt(p * (1 - p) / x.size))


def _at(rows: list[dict[str, Any]], br: float, key: str) -> float:
    return float(next(r[key] for r in rows if abs(r["model_br"] - br) < 1e-9))


def check_claims(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The paper's Table 1 claims about QA cost and identification, checked on the curve.

    With static = the curve at `STATIC_BR` and KRR-RL = the curve at each of table1's rates.
    """
    q = {br: _at(rows, br, "qa_cost") for br in (STATIC_BR, *BLOCKING_RATES)}
    ident = {br: _at(rows, br, "identified") for br in (STATIC_BR, *BLOCKING_RATES)}
    rates = BLOCKING_RATES
    rising = all(q[a] < q[b] for a, b in itertools.pairwise(rates))
    out = [{"claim": "KRR-RL's QA cost rises with br (" + ", ".join(f"{r:g}" for r in rates)
            + ")", "holds": rising,
            "measured": ", ".join(f"{q[r]:.2f}" for r in rates)}]
    for br in rates:
        out.append({"claim": f"KRR-RL asks less than static at br {br:g}",
                    "holds": q[br] < q[STATIC_BR],
                    "measured": f"{q[br]:.2f} vs {q[STATIC_BR]:.2f}"})
    for br in rates:
        out.append({"claim": f"KRR-RL identifies more than static at br {br:g}",
                    "holds": ident[br] > ident[STATIC_BR],
                    "measured": f"{ident[br]:.3f} vs {ident[STATIC_BR]:.3f}"})
    return out


def _notes(claims: list[dict[str, Any]], solver_seeds: int = 1) -> list[str]:
    def held(c: dict[str, Any]) -> str:
        yes = "yes" if c["holds"] else "no"
        return yes if solver_seeds == 1 else f"{yes} ({c['held_at']} of {solver_seeds})"

    lines = "\n".join(f"| {c['claim']} | {held(c)} | {c['measured']} |" for c in claims)
    return [
        "**model_br**: the blocking rate the robot's navigation model was learned at (R-Max, "
        "as in table1); **qa_cost**: mean Σ question costs of the first dialog (qa_se: its "
        "standard error); **identified**: share of first dialogs that served the true "
        "request (identified_se: its binomial standard error; the rows share their draws, so "
        "their differences are less noisy than that); **td_correct**: the model's mean T^D "
        "of a correct serve (prior-weighted). "
        "Every row runs the same requests with the same draws and one solver seed, so only "
        "the model differs. Static = the row at br 0.3, KRR-RL = the rows at 0.1, 0.5, 0.7.",
        "The paper's Table 1 claims that are claims about this curve (its static QA cost is "
        "flat because the static robot's curve point never moves):\n\n"
        "| claim | holds | measured |\n|---|---|---|\n" + lines,
        "The first claim and the three 'asks less' claims can hold together only if the curve "
        "rises from 0.1 to 0.5 to 0.7 while its point at 0.3 lies above all three: it would "
        "have to fall between 0.3 and 0.5. The paper's figures (static "
        + ", ".join(f"{r['qa_cost']:.2f}" for r in TABLE1_PAPER if r["policy"] == "static")
        + "; KRR-RL "
        + ", ".join(f"{r['qa_cost']:.2f}" for r in TABLE1_PAPER if r["policy"] == "krr-rl")
        + ") ask for that shape.",
    ]


def _plot(ctx: BenchContext, rows: list[dict[str, Any]]) -> Any:
    plt = pyplot()

    br = [r["model_br"] for r in rows]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, key, label in ((axes[0], "qa_cost", "QA cost of the first dialog"),
                           (axes[1], "identified", "first dialog identified")):
        label_ours = "ours (robot with a model learned at br)"
        if f"{key}_sd" in rows[0]:  # --solver-seeds: mean ± sd over the solver seeds
            ax.errorbar(br, [r[key] for r in rows], yerr=[r[f"{key}_sd"] for r in rows],
                        fmt="o-", capsize=3, label=label_ours + ", ± sd over solver seeds")
        else:
            ax.plot(br, [r[key] for r in rows], "o-", label=label_ours)
        paper_key = "qa_cost" if key == "qa_cost" else "fulfilled"
        static = [p for p in TABLE1_PAPER if p["policy"] == "static"]
        krr = [p for p in TABLE1_PAPER if p["policy"] == "krr-rl"]
        ax.plot([p["br"] for p in krr], [p[paper_key] for p in krr], "s--", color="tab:red",
                label="paper KRR-RL (model br = actual br)")
        static_mean = float(np.mean([p[paper_key] for p in static]))
        ax.axhline(static_mean, color="tab:red", ls=":", lw=0.8)
        ax.plot([STATIC_BR], [static_mean], "X", color="tab:red", ms=9,
                label="paper static (model br 0.3), mean over br")
        ax.axvline(STATIC_BR, color="grey", lw=0.8)
        ax.set_xlabel("blocking rate the model was learned at")
        ax.set_ylabel(label + ("" if key == "qa_cost" else " (paper: fulfilled)"))
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="upper left")
    fig.suptitle("The dialog's caution follows the learned blocking rate")
    fig.tight_layout()
    return save_figure(ctx, fig, "caution.png")

"""`bench table1`: static policy vs KRR-RL in delivery tasks at blocking rates 0.1, 0.5, 0.7.

Static: the robot's navigation model was learned under br = 0.3 and never updated, so both its
dialog policy (through T^D) and its navigation policies come from that model. KRR-RL: the model
is learned under the actual br. Both run the same deliveries (same true requests, same seed
per br) in the true grid simulator at the actual br, with the same simulated people.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import stats

from assistant.dialog.policy import DialogPolicy, compute_policy, sample_requests
from assistant.dialog.pomdp import ObservationParams, build_model
from assistant.dialog.serve_model import NavKnowledge
from experiments import dialog_world as dw
from experiments.common import BenchContext, BenchResult, progress
from experiments.delivery import DeliveryBatch, deliver_batch

FloatArray = npt.NDArray[np.float64]

NAME = "table1"
SUMMARY = "static policy (learned at br=0.3) vs KRR-RL: reward, fulfilled, QA cost, p-value"
DEFAULT_TRIALS = 10_000

BLOCKING_RATES: tuple[float, ...] = (0.1, 0.5, 0.7)
STATIC_BR = 0.3
SIM_PARAMS = ObservationParams(value_accuracy=0.45, value_unknown=0.1, confirm_accuracy=0.85,
                               confirm_unknown=0.05)
"""Simulated recognition (people and the robot's model): chosen so that the static policy's QA
cost lands near the paper's 20.9 and its first dialog identifies about 0.88 of the requests,
near the paper's static 0.85 (docs/calibration.md; the figures `bench table1` prints are in
docs/results.md)."""

PAPER: list[dict[str, Any]] = [
    {"br": 0.1, "policy": "static", "reward": 182.07, "fulfilled": 0.851, "qa_cost": 20.86},
    {"br": 0.1, "policy": "krr-rl", "reward": 206.21, "fulfilled": 0.932, "qa_cost": 18.73,
     "p_value": 0.028},
    {"br": 0.5, "policy": "static", "reward": 30.54, "fulfilled": 0.853, "qa_cost": 20.84},
    {"br": 0.5, "policy": "krr-rl", "reward": 58.44, "fulfilled": 0.927, "qa_cost": 18.98,
     "p_value": 0.035},
    {"br": 0.7, "policy": "static", "reward": -40.33, "fulfilled": 0.847, "qa_cost": 20.94},
    {"br": 0.7, "policy": "krr-rl", "reward": -14.50, "fulfilled": 0.905, "qa_cost": 20.56,
     "p_value": 0.049},
]

COLUMNS = ("br", "policy", "reward", "fulfilled", "qa_cost", "p_value", "p_paired", "identified",
           "nav_reward", "questions")


@dataclass(frozen=True, slots=True)
class Robot:
    """One robot configuration: its navigation knowledge and the dialog policy built on it."""

    knowledge: NavKnowledge
    policy: DialogPolicy


def knowledge_for(ctx: BenchContext, br: float) -> NavKnowledge:
    """The navigation model learned under blocking rate `br` (see `dialog_world`)."""
    office = dw.office_of(ctx)
    return dw.learned_knowledge(office, br, ctx.settings.seed,
                                tuple(str(p) for p in ctx.settings.kb_paths))


def robot_for(ctx: BenchContext, knowledge: NavKnowledge, rng: np.random.Generator,
              params: ObservationParams | None = None,
              extra_points: FloatArray | None = None) -> Robot:
    """Build the dialog model on `knowledge`'s T^D and solve it.

    The serve reward is the paper's plus `NavKnowledge.serve_extra` (expected navigation
    reward, `dialog_world.WRONG_SERVE_PENALTY` for a wrong serve), as at run time.
    `params`: the recognition channel (None: `SIM_PARAMS`); `extra_points`: beliefs the policy
    will be asked about (see `compute_policy`).
    """
    kb = dw.kb_of(ctx)
    reqs = kb.requests()
    model = build_model(reqs, kb.request_prior(), knowledge.delivery_success(reqs),
                        SIM_PARAMS if params is None else params, vocabulary=kb.vocabulary,
                        serve_extra=knowledge.serve_extra(reqs))
    return Robot(knowledge, compute_policy(model, rng, extra_points=extra_points))


def _row(br: float, name: str, b: DeliveryBatch) -> dict[str, Any]:
    return {
        "br": br, "policy": name, "reward": float(b.reward.mean()),
        "fulfilled": float(b.fulfilled.mean()), "qa_cost": float(b.dialog.qa_cost.mean()),
        "identified": float(b.dialog.correct.mean()), "nav_reward": float(b.nav_reward.mean()),
        "questions": float(b.dialog.questions.mean()),
    }


def run(ctx: BenchContext) -> BenchResult:
    """Run the experiment (10,000 deliveries per policy and blocking rate by default)."""
    seed = ctx.settings.seed
    office = dw.office_of(ctx)
    static = robot_for(ctx, knowledge_for(ctx, STATIC_BR), np.random.default_rng([seed, 3]))
    rows: list[dict[str, Any]] = []
    sources = {static.knowledge.source}
    for k, br in enumerate(progress(ctx, BLOCKING_RATES, "table1 br", len(BLOCKING_RATES))):
        krr = robot_for(ctx, knowledge_for(ctx, br), np.random.default_rng([seed, 10 + k]))
        sources.add(krr.knowledge.source)
        world = office.with_blocking_rate(br)
        truth = sample_requests(static.policy.model, ctx.trials,
                                np.random.default_rng([seed, 20 + k]))
        batches = {}
        for name, robot in (("static", static), ("krr-rl", krr)):
            rng = np.random.default_rng([seed, 30 + k])  # same draws for both policies
            legs = dw.GridLegRunner(world, robot.knowledge, rng)
            batches[name] = deliver_batch(robot.policy, truth, legs, rng)
        krr_r, static_r = batches["krr-rl"].reward, batches["static"].reward
        welch = stats.ttest_ind(krr_r, static_r, equal_var=False)
        paired = stats.ttest_rel(krr_r, static_r)  # delivery i: the same true request for both
        rows.append(_row(br, "static", batches["static"]))
        rows.append({**_row(br, "krr-rl", batches["krr-rl"]), "p_value": float(welch.pvalue),
                     "p_paired": float(paired.pvalue)})
    return BenchResult(rows=rows, paper=PAPER, columns=COLUMNS, notes=_notes(sources),
                       extra={"sim_params": _params_dict(SIM_PARAMS),
                              "navigation_source": sorted(sources)})


def _params_dict(p: ObservationParams) -> dict[str, float]:
    return {"value_accuracy": p.value_accuracy, "value_unknown": p.value_unknown,
            "confirm_accuracy": p.confirm_accuracy, "confirm_unknown": p.confirm_unknown}


def _notes(sources: set[str]) -> list[str]:
    p = SIM_PARAMS
    return [
        "**Overall reward** of one delivery = −(QA cost) + (+80 if fulfilled else −80) + "
        "navigation reward, where navigation reward = (+100 if fulfilled else −100) − 1 × (moves "
        "of every leg driven): the navigation task's R_max = 100 bonus once on arriving at the "
        "true room, or its penalty once when a leg is trapped or cut off at 200 moves. A "
        "correct serve drives one leg (shop→room); a wrong one drives shop→served room, back to "
        "the shop and (after the second dialog, assumed correct and free, as in the paper) "
        "shop→true room. The dialog POMDP's serve reward is the paper's 80·T^D − 80·(1 − T^D) "
        "plus the expected navigation reward of that serve under the robot's model "
        "(100·(2·T^D − 1) − E[moves]), so the policy optimises the reward reported here. "
        "**fulfilled** = every leg arrived (dialog and navigation both succeeded); "
        "**identified** = the first dialog served the true request; **qa_cost** = Σ question "
        "costs (2.0 general, 1.5 confirming; the opening request is free). p_value: Welch's "
        "t-test on the reward, KRR-RL vs static; p_paired: the paired t-test on the same "
        "rewards, delivery i of both robots serving the same true request i with the same "
        "seed. Welch treats the two samples as independent, which they are not (shared "
        "requests); pairing removes the spread the requests cause, but most of the spread is "
        "whether a delivery failed, which the request hardly predicts, so the two agree "
        "closely.",
        f"Simulated recognition (people's channel = the robot's observation model): general "
        f"answers right {p.value_accuracy:.0%} of the time when heard (unknown "
        f"{p.value_unknown:.0%}), yes/no right {p.confirm_accuracy:.0%} (unknown "
        f"{p.confirm_unknown:.0%}); chosen so that the static policy's QA cost lands near the "
        "paper's 20.9 (the QA cost of the static policy peaks at about 19 over value accuracy "
        "0.35-0.55 and yes/no accuracy 0.7-0.9).",
        "Navigation knowledge: " + "; ".join(sorted(sources)) + ".",
    ]

"""`bench table1`: static policy vs KRR-RL in delivery tasks at blocking rates 0.1, 0.5, 0.7.

Static: the robot's navigation model was learned under br = 0.3 and never updated, so both its
dialog policy (through T^D) and its navigation policies come from that model. KRR-RL: that
model updated by learning at the actual br (`krr_knowledge_for`). Both run the same deliveries
(same true requests, same seed per br) in the true grid simulator at the actual br, with the
same simulated people. `--solver-seeds N` repeats the dialog policies' solves with N solver
seeds (`experiments.spread`).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import stats

from assistant.dialog import scaled
from assistant.dialog.policy import compute_policy, sample_requests
from assistant.dialog.pomdp import ObservationParams, build_model
from assistant.dialog.scaled_model import of_model
from assistant.dialog.serve_model import WRONG_SERVE_PENALTY, NavKnowledge
from assistant.settings import DialogKind
from experiments import dialog_world as dw
from experiments.common import BenchContext, BenchResult, progress
from experiments.delivery import DeliveryBatch, deliver_batch
from experiments.simulate import ExperimentPolicy
from experiments.spread import aggregate, solver_rng, spread, spread_note

FloatArray = npt.NDArray[np.float64]

NAME = "table1"
SUMMARY = "static policy (learned at br=0.3) vs KRR-RL: reward, fulfilled, QA cost, p-value"
DEFAULT_TRIALS = 10_000

BLOCKING_RATES: tuple[float, ...] = (0.1, 0.5, 0.7)
STATIC_BR = 0.3
SIM_SKILL = 0.15
"""The simulated recogniser's skill: on every slot it hears the true value this share of the
way from chance to certain, ``1/m + SIM_SKILL (1 - 1/m)`` for a slot of m values, and spreads
its errors evenly over the other values (`sim_accuracy`)."""


def sim_accuracy(m: int, skill: float = SIM_SKILL) -> float:
    """P(the true value is heard | a value is heard) on a slot of `m` values."""
    return round(1.0 / m + skill * (1.0 - 1.0 / m), 3)


SLOT_SIZES = (("item", 3), ("room", 5), ("person", 2))
"""The default office's slots and their sizes (a --kb person keeps the person's rate, which
stays above chance for up to 5 persons)."""

SIM_PARAMS = ObservationParams(
    value_accuracy=sim_accuracy(5), value_unknown=0.1, confirm_accuracy=0.85,
    confirm_unknown=0.05,
    slot_accuracy=tuple((slot, sim_accuracy(m)) for slot, m in SLOT_SIZES))
"""Simulated recognition (people and the robot's model): per slot, better than chance on every
slot (item .433, room .32, person .575; 10 % unknown), yes/no 85 % (5 % unknown). The skill is
chosen so that the static policy's QA cost lands near the paper's 20.9 and its first dialog
identifies about .86 of the requests, near the paper's static .85 (docs/calibration.md; the
figures `bench table1` prints are in docs/results.md). One accuracy for every slot (the
earlier 0.45) made the wrong person more likely to be heard than the right one."""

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
           "nav_reward", "questions", "learn_episodes", "refreshes")


@dataclass(frozen=True, slots=True)
class Robot:
    """One robot configuration: its navigation knowledge and the dialog policy built on it."""

    knowledge: NavKnowledge
    policy: ExperimentPolicy


def krr_knowledge_for(ctx: BenchContext, br: float) -> tuple[NavKnowledge, dict[str, Any]]:
    """KRR-RL's model at `br` and what its learning did (`krr_start`: how it starts).

    "outdated" (the paper's setup, the default): from the static robot's br-0.3 knowledge,
    updated by Procedure 1 in the world at `br` (`dialog_world.updated_knowledge`); "scratch":
    learned at `br` from nothing.
    """
    if ctx.krr_start == "scratch":
        return knowledge_for(ctx, br), {"learn_from": "scratch"}
    up = dw.updated_knowledge(dw.office_of(ctx), STATIC_BR, br, ctx.settings.seed,
                              tuple(str(p) for p in ctx.settings.kb_paths),
                              dw.LEG_STAKES[ctx.leg_stake])
    return up.knowledge, {"learn_from": f"br {STATIC_BR:g}", "learn_episodes": up.episodes,
                          "learn_ended": up.ended, "learn_steps": up.steps,
                          "refreshes": up.refreshes, "forgotten": up.forgotten}


def knowledge_for(ctx: BenchContext, br: float) -> NavKnowledge:
    """The navigation model learned under blocking rate `br` (see `dialog_world`)."""
    office = dw.office_of(ctx)
    return dw.learned_knowledge(office, br, ctx.settings.seed,
                                tuple(str(p) for p in ctx.settings.kb_paths),
                                dw.LEG_STAKES[ctx.leg_stake])


def robot_for(ctx: BenchContext, knowledge: NavKnowledge, rng: np.random.Generator,
              params: ObservationParams | None = None,
              extra_points: FloatArray | None = None, nav_blind: bool = False) -> Robot:
    """Build the dialog model on `knowledge`'s T^D and solve it.

    The serve reward is the paper's plus `NavKnowledge.serve_extra` (expected navigation
    reward, `dialog_world.WRONG_SERVE_PENALTY` for a wrong serve), as at run time.
    `params`: the recognition channel (None: `SIM_PARAMS`); `extra_points`: beliefs the policy
    will be asked about (see `compute_policy`); `nav_blind`: a dialog that ignores navigation
    (T^D the identity, the paper's plain +-80 serve reward, no extra terms). With
    ``--dialog scaled`` the summary-space manager plans on the same model (`rng` draws its
    sampled summary dynamics; `extra_points` is unused).
    """
    kb = dw.kb_of(ctx)
    reqs = kb.requests()
    penalty = WRONG_SERVE_PENALTY if ctx.wrong_serve_penalty is None else ctx.wrong_serve_penalty
    td = np.eye(len(reqs)) if nav_blind else knowledge.delivery_success(reqs)
    extra = None if nav_blind else knowledge.serve_extra(reqs, penalty)
    model = build_model(reqs, kb.request_prior(), td,
                        SIM_PARAMS if params is None else params, vocabulary=kb.vocabulary,
                        serve_extra=extra)
    if ctx.dialog.resolve(model.n) is DialogKind.SCALED:
        return Robot(knowledge, scaled.solve(model, of_model(model), rng))
    return Robot(knowledge, compute_policy(model, rng, extra_points=extra_points))


def _row(br: float, name: str, b: DeliveryBatch) -> dict[str, Any]:
    qa = b.dialog.qa_cost
    return {
        "br": br, "policy": name, "reward": float(b.reward.mean()),
        "fulfilled": float(b.fulfilled.mean()), "qa_cost": float(qa.mean()),
        "qa_se": float(qa.std(ddof=1) / np.sqrt(qa.size)) if qa.size > 1 else 0.0,
        "identified": float(b.dialog.correct.mean()), "nav_reward": float(b.nav_reward.mean()),
        "questions": float(b.dialog.questions.mean()),
    }


@dataclass(frozen=True, slots=True)
class Solve:
    """One solver seed's Table 1: its rows, the rewards behind them, the models' sources."""

    rows: list[dict[str, Any]]
    rewards: dict[float, tuple[FloatArray, FloatArray]]
    """Per br, the static and KRR-RL rewards of every delivery."""
    sources: set[str]


def solve_and_deliver(ctx: BenchContext, solver_seed: int = 0) -> Solve:
    """Both robots' policies solved with `solver_seed`, run on the experiment seed's deliveries.

    The learning, the true requests and the deliveries' draws depend on the experiment seed
    only; the solver seed changes only the point-based solver's draws (`spread.solver_rng`).
    """
    seed = ctx.settings.seed
    office = dw.office_of(ctx)
    static = robot_for(ctx, knowledge_for(ctx, STATIC_BR), solver_rng(seed, 3, solver_seed),
                       nav_blind=ctx.static == "nav-blind")
    rows: list[dict[str, Any]] = []
    rewards: dict[float, tuple[FloatArray, FloatArray]] = {}
    sources = {static.knowledge.source}
    for k, br in enumerate(progress(ctx, BLOCKING_RATES, "table1 br", len(BLOCKING_RATES))):
        krr_know, learning = krr_knowledge_for(ctx, br)
        krr = robot_for(ctx, krr_know, solver_rng(seed, 10 + k, solver_seed))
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
                     "p_paired": float(paired.pvalue), **learning})
        rewards[br] = (static_r, krr_r)
    return Solve(rows, rewards, sources)


def run(ctx: BenchContext) -> BenchResult:
    """Run the experiment (10,000 deliveries per policy and blocking rate by default).

    With `--solver-seeds N` > 1 the policies are solved N times (`solver_seeded`).
    """
    if ctx.solver_seeds > 1:
        return solver_seeded(ctx)
    seed = ctx.settings.seed
    one = solve_and_deliver(ctx)
    rows, sources = one.rows, one.sources
    claims = check_claims(rows)
    extra = _extra(ctx, sources, claims)
    extra["paper_protocol"] = paper_protocol(one.rewards, np.random.default_rng([seed, 99]))
    return BenchResult(rows=rows, paper=PAPER, columns=COLUMNS,
                       notes=_notes(sources) + _learning_notes(ctx, rows) + _claim_notes(claims)
                       + _protocol_notes(extra.get("paper_protocol")), extra=extra)


def _extra(ctx: BenchContext, sources: set[str], claims: dict[str, bool]) -> dict[str, Any]:
    return {"sim_params": _params_dict(SIM_PARAMS), "navigation_source": sorted(sources),
            "claims": claims, "krr_start": ctx.krr_start, "learn_budget": dw.LEARN_EPISODES,
            "static": ctx.static, "leg_stake": ctx.leg_stake, "dialog": ctx.dialog.value,
            "wrong_serve_penalty": WRONG_SERVE_PENALTY
            if ctx.wrong_serve_penalty is None else ctx.wrong_serve_penalty}


SPREAD_KEYS = ("reward", "fulfilled", "qa_cost", "identified", "nav_reward", "questions")
"""The cells `--solver-seeds` reports as mean and spread over the solver seeds."""

SPREAD_COLUMNS = ("br", "policy", "reward", "reward_sd", "gain", "gain_sd", "p_max",
                  "fulfilled", "fulfilled_sd", "qa_cost", "qa_cost_sd", "identified",
                  "identified_sd", "learn_episodes", "refreshes")


def solver_seeded(ctx: BenchContext) -> BenchResult:
    """Table 1 with the policies solved with solver seeds 0..N-1, everything else fixed.

    Rows: each cell's mean over the solver seeds, `_sd` its standard deviation (`_ci95` in the
    JSON: the 95 % interval's half-width); KRR-RL's rows add its reward gain over static
    (mean, sd) and `p_max`, the largest Welch p over the solver seeds. The claims are checked
    per solver seed (the JSON's `claims`: held with every one; `per_solver_seed`: each solve's
    rows, claims and paper protocol). The learning is shared by all solves (it does not depend
    on the solver).
    """
    seed = ctx.settings.seed
    solves = [solve_and_deliver(ctx, j) for j in range(ctx.solver_seeds)]
    rows = aggregate([s.rows for s in solves], ("br", "policy"), SPREAD_KEYS)
    for row in rows:
        if row["policy"] != "krr-rl":
            continue
        per = [_krr_gain(s.rows, row["br"]) for s in solves]
        g = spread([gain for gain, _ in per])
        first = next(r for r in solves[0].rows if r["br"] == row["br"]
                     and r["policy"] == "krr-rl")
        row.update({"gain": g.mean, "gain_sd": g.sd, "gain_ci95": g.ci95,
                    "p_max": max(p for _, p in per)},
                   **{k: first[k] for k in ("learn_episodes", "refreshes", "forgotten",
                                            "learn_ended") if k in first})
    claims = [check_claims(s.rows) for s in solves]
    protocols = [paper_protocol(s.rewards, np.random.default_rng([seed, 99])) for s in solves]
    sources = set().union(*(s.sources for s in solves))
    extra = _extra(ctx, sources, {name: all(c[name] for c in claims) for name in claims[0]})
    extra.update({
        "solver_seeds": list(range(ctx.solver_seeds)),
        "per_solver_seed": [{"solver_seed": j, "rows": s.rows, "claims": c,
                             "paper_protocol": pp}
                            for j, (s, c, pp) in enumerate(zip(solves, claims, protocols,
                                                               strict=True))]})
    return BenchResult(rows=rows, paper=PAPER, columns=SPREAD_COLUMNS,
                       notes=[_spread_note(ctx.solver_seeds), *_notes(sources),
                              *_learning_notes(ctx, rows), *_spread_claim_notes(claims),
                              *_spread_protocol_notes(protocols)], extra=extra)


def _krr_gain(rows: list[dict[str, Any]], br: float) -> tuple[float, float]:
    """KRR-RL's reward minus static's at `br`, and its Welch p."""
    at = {r["policy"]: r for r in rows if r["br"] == br}
    return (float(at["krr-rl"]["reward"] - at["static"]["reward"]),
            float(at["krr-rl"]["p_value"]))


def _spread_note(n: int) -> str:
    return spread_note(n, "every policy is solved once per solver seed, with the learning, the "
                       "true requests and the deliveries' draws fixed by the experiment seed. "
                       "Each cell is the mean over the solver seeds; `_sd` is their sample "
                       "standard deviation", ". **gain**: KRR-RL's reward minus static's; "
                       "**p_max**: the largest Welch p over the solver seeds.")


def _spread_claim_notes(claims: list[dict[str, bool]]) -> list[str]:
    n = len(claims)
    held = [sum(c[name] for c in claims) for name in claims[0]]
    every = sum(h == n for h in held)
    return [f"Table 1 claims over {n} solver seeds: {every} of {len(held)} hold with every "
            "solver seed: " + "; ".join(f"{name}: {h} of {n}"
                                        for name, h in zip(claims[0], held, strict=True))
            + "."]


def _spread_protocol_notes(protocols: list[list[dict[str, float]]]) -> list[str]:
    brs = [r["br"] for r in protocols[0]]
    cells = []
    for i, br in enumerate(brs):
        s = spread([p[i]["share_p_below_05"] for p in protocols])
        cells.append(f"{s.text(2)} at br {br:g}")
    return [f"The paper's protocol ({PROTOCOL_SAMPLE} random trials per robot, Welch's t-test, "
            f"repeated {PROTOCOL_REPEATS} times), share of repeats with p < .05, mean ± sd over "
            "the solver seeds: " + ", ".join(cells) + "."]


def _params_dict(p: ObservationParams) -> dict[str, Any]:
    return {"value_accuracy": dict(p.slot_accuracy) or p.value_accuracy,
            "value_unknown": p.value_unknown, "confirm_accuracy": p.confirm_accuracy,
            "confirm_unknown": p.confirm_unknown, "skill": SIM_SKILL}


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
        "Simulated recognition (people's channel = the robot's observation model): general "
        "answers right " + ", ".join(f"{slot} {p.accuracy_of(slot):.0%}" for slot, _ in
                                     SLOT_SIZES)
        + f" of the time when heard (chance plus {SIM_SKILL:.0%} of the way to certain, "
        f"errors spread evenly over the other values; unknown {p.value_unknown:.0%}), yes/no "
        f"right {p.confirm_accuracy:.0%} (unknown {p.confirm_unknown:.0%}); the skill is chosen "
        "so that the static policy's QA cost lands near the paper's 20.9 (skill .15, .25: "
        "QA cost 20.67, 20.29 and identification .864, .874 on 3,000 dialogs at br 0.3).",
        "Navigation knowledge: " + "; ".join(sorted(sources)) + ".",
    ]


def check_claims(rows: list[dict[str, Any]]) -> dict[str, bool]:
    """The paper's Table 1 claims (as the issue restates them), each yes or no.

    Static's QA cost is flat when its range over the br is within three standard errors of a
    row's mean (its dialog policy is the same at every br; only the sampled requests differ).
    """
    def at(br: float, policy: str, key: str) -> float:
        return float(next(r[key] for r in rows if abs(r["br"] - br) < 1e-9
                          and r["policy"] == policy))

    brs = sorted({float(r["br"]) for r in rows})
    qa = [at(b, "krr-rl", "qa_cost") for b in brs]
    static_qa = [at(b, "static", "qa_cost") for b in brs]
    se = max(float(r.get("qa_se", 0.0)) for r in rows)
    return {
        "reward higher, p < .05, at every br": all(
            at(b, "krr-rl", "reward") > at(b, "static", "reward")
            and at(b, "krr-rl", "p_value") < 0.05 for b in brs),
        "fulfils more at br 0.5 and 0.7": all(
            at(b, "krr-rl", "fulfilled") > at(b, "static", "fulfilled")
            for b in brs if b >= 0.5),
        "asks less at br 0.1": all(at(b, "krr-rl", "qa_cost") < at(b, "static", "qa_cost")
                                   for b in brs if b <= 0.1),
        "KRR-RL's QA cost rises with br": all(a < b for a, b in itertools.pairwise(qa)),
        "static QA cost flat": max(static_qa) - min(static_qa) <= 3 * se,
    }


def _claim_notes(claims: dict[str, bool]) -> list[str]:
    held = sum(claims.values())
    return [f"Table 1 claims: {held} of {len(claims)} hold: " + "; ".join(
        f"{name}: {'yes' if ok else 'no'}" for name, ok in claims.items()) + "."]


def _learning_notes(ctx: BenchContext, rows: list[dict[str, Any]]) -> list[str]:
    if ctx.krr_start == "scratch":
        return ["KRR-RL learned each br from scratch (`--krr-start scratch`)."]
    parts = [f"br {r['br']:g}: {r['learn_episodes']} episodes ({r['learn_ended']}), "
             f"refresh rule fired {r['refreshes']} times, {r['forgotten']} contexts forgotten"
             for r in rows if r["policy"] == "krr-rl"]
    return [f"KRR-RL starts from the static robot's br-{STATIC_BR:g} knowledge and learns in "
            "the new world with Procedure 1 (agents resume from the stored counts and the "
            "knowledge base's partial model; the drift rule and the area confirmation refresh "
            f"what changed) until every task converged, at most {dw.LEARN_EPISODES} episodes "
            "(learned once per br, shared by all trials): " + "; ".join(parts) + "."]


PROTOCOL_SAMPLE = 100
"""Trials per robot in one repeat of the paper's test ("100 randomly selected trials")."""
PROTOCOL_REPEATS = 1000


def paper_protocol(rewards: dict[float, tuple[FloatArray, FloatArray]], rng: np.random.Generator,
                   sample: int = PROTOCOL_SAMPLE, repeats: int = PROTOCOL_REPEATS
                   ) -> list[dict[str, float]]:
    """The paper's p-values: Welch's t-test on `sample` random trials per robot, repeated.

    Per br, the share of `repeats` draws (each robot's trials drawn independently, with
    replacement) whose p is below .05, and the median p.
    """
    out = []
    for br, (static_r, krr_r) in rewards.items():
        a = static_r[rng.integers(0, static_r.size, (repeats, sample))]
        b = krr_r[rng.integers(0, krr_r.size, (repeats, sample))]
        p = stats.ttest_ind(b, a, axis=1, equal_var=False).pvalue
        p = np.where(np.isnan(p), 1.0, p)
        out.append({"br": br, "share_p_below_05": float((p < 0.05).mean()),
                    "median_p": float(np.median(p)), "sample": sample, "repeats": repeats})
    return out


def _protocol_notes(protocol: list[dict[str, float]] | None) -> list[str]:
    if not protocol:
        return []
    return [f"The paper's protocol ({PROTOCOL_SAMPLE} random trials per robot, Welch's t-test, "
            f"repeated {PROTOCOL_REPEATS} times): share of repeats with p < .05 " + ", ".join(
                f"{r['share_p_below_05']:.2f} at br {r['br']:g} (median p {r['median_p']:.3g})"
                for r in protocol) + "."]

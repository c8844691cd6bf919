"""The dialog policy: the point-based solve of a `DialogModel`, plus the 20-turn truncation rule."""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from assistant.dialog.belief import update
from assistant.dialog.finite import HorizonPolicy, horizon_bound, pbvi_horizon
from assistant.dialog.pomdp import ActionKind, DialogModel
from assistant.dialog.solver import (
    AlphaPolicy,
    ExplorePolicy,
    SolveResult,
    density,
    sample_beliefs,
)
from assistant.dialog.warm import Plans, pbvi_horizon_recorded, warm_horizon
from bus.errors import BadInputError
from speech.protocols import Observation

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


def sample_requests(model: DialogModel, m: int, rng: np.random.Generator) -> IntArray:
    """Draw `m` true requests from the model's prior."""
    return rng.choice(model.n, size=m, p=model.prior).astype(np.int64)


def opening_observations(obs_prob: FloatArray, model: DialogModel, truth: IntArray,
                         rng: np.random.Generator) -> IntArray:
    """Simulate the opening request sentence: one heard observation per slot, [m, 3].

    Each slot is heard independently through its general-question channel `obs_prob[k]` (the
    general question about slot k is action k): a value of the slot or ``unknown``.
    """
    m = truth.size
    out = np.empty((m, len(model.slots)), dtype=np.int64)
    for k, slot in enumerate(model.slots):
        off = model.slot_offset(slot)
        cols = np.array([*range(off, off + len(model.values[k])), model.unknown])
        probs = obs_prob[k][truth][:, cols]
        cum = np.cumsum(probs, axis=1)
        draw = np.minimum(np.sum(cum <= rng.random((m, 1)) * cum[:, -1:], axis=1),
                          len(cols) - 1)
        out[:, k] = cols[draw]
    return out


def opening_likelihood(model: DialogModel, heard: IntArray) -> FloatArray:
    """The robot's likelihood [m, n] of opening observations `heard` ([m, 3])."""
    lik = np.ones((heard.shape[0], model.n))
    for k in range(len(model.slots)):
        lik *= model.obs_prob[k][:, heard[:, k]].T
    return lik


def opening_beliefs(model: DialogModel, m: int, rng: np.random.Generator
                    ) -> tuple[IntArray, FloatArray]:
    """True requests drawn from the prior and the beliefs after their opening sentences."""
    truth = sample_requests(model, m, rng)
    heard = opening_observations(model.obs_prob, model, truth, rng)
    b = model.prior[None, :] * opening_likelihood(model, heard)
    return truth, b / b.sum(axis=1, keepdims=True)


def partial_opening_beliefs(model: DialogModel) -> FloatArray:
    """The belief after every opening that names some slots right and leaves the rest out.

    One per distinct (subset of slots, values named): 72 for 3 items, 5 rooms and 2 persons,
    heard through the pooled channel the policy plans on; with confidence bins
    (`ObservationParams.value_bins`) the same openings again as heard at each bin's accuracy,
    since the belief update moves by the bin: a clear opening of a calibrated channel gives a
    sharper belief than the pooled rates do, and the policy needs points there too.
    "bring a coke" names the item only, which a sharp channel's `value_unknown` (1 % a slot
    for a person typing) makes rare among the sampled openings; `run` and `chat` add these so
    their policy has a point at every such belief.
    """
    n_slots = len(model.slots)
    heard = set()
    for i in range(model.n):
        for named in itertools.product((False, True), repeat=n_slots):
            heard.add(tuple(model.slot_offset(slot) + int(model.value_index[i, k]) if named[k]
                            else model.unknown for k, slot in enumerate(model.slots)))
    rows = np.array(sorted(heard), dtype=np.int64)
    liks = [opening_likelihood(model, rows)]
    for low, _high, _acc in model.params.value_bins:  # the same openings heard at each bin
        lik = np.ones((len(rows), model.n))
        for k, slot in enumerate(model.slots):
            for r in np.flatnonzero(rows[:, k] != model.unknown):
                value = model.values[k][int(rows[r, k]) - model.slot_offset(slot)]
                lik[r] *= model.slot_likelihood(slot, value, low)
        liks.append(lik)
    b = model.prior[None, :] * np.vstack(liks)
    return np.asarray(b / b.sum(axis=1, keepdims=True))


def _explorer(model: DialogModel, eps: float = 0.3) -> ExplorePolicy:
    """Exploration for belief sampling: mostly ask/confirm the likeliest value of a slot."""
    n_slots = len(model.slots)
    confirm_base = np.array([n_slots + model.slot_offset(s) for s in model.slots])
    questions = np.array([a for a, spec in enumerate(model.actions)
                          if spec.kind is not ActionKind.SERVE])

    def explore(beliefs: FloatArray, rng: np.random.Generator) -> IntArray:
        m = len(beliefs)
        slot = rng.integers(n_slots, size=m)
        out = questions[rng.integers(questions.size, size=m)]
        for k in range(n_slots):
            rows = np.flatnonzero(slot == k)
            if rows.size == 0:
                continue
            marg = np.zeros((rows.size, len(model.values[k])))
            np.add.at(marg.T, model.value_index[:, k], beliefs[rows].T)
            top = np.argmax(marg, axis=1)
            confident = marg[np.arange(rows.size), top] > 0.4
            greedy = np.where(confident, confirm_base[k] + top, k)
            use = rng.random(rows.size) >= eps
            out[rows[use]] = greedy[use]
        return out.astype(np.int64)

    return explore


@dataclass(frozen=True, slots=True)
class DialogPolicy:
    """A solved dialog model: one value function per number of questions left.

    After `max_turns` questions the robot must serve: it serves the most likely request
    (truncation, as in the paper), otherwise the stage policy with ``max_turns - asked``
    questions left decides.
    """

    model: DialogModel
    plan: HorizonPolicy
    result: SolveResult
    plans: Plans | None = None
    """The plans behind `plan`'s vectors, kept by `compute_policy(record_plans=True)` for a
    warm re-solve (`warm_policy`); None otherwise."""

    @property
    def alpha(self) -> AlphaPolicy:
        """The value function of the first decision (all questions still allowed)."""
        return self.plan.stages[-1]

    def update(self, b: FloatArray, action: int, obs: Observation) -> FloatArray:
        """Bayes' rule for one answer (`belief.update` on the flat model)."""
        return update(b, action, obs, self.model)

    def act(self, b: FloatArray, questions_asked: int) -> tuple[int, bool]:
        """(action index, truncated) for belief `b` after `questions_asked` questions."""
        to_go = self.model.max_turns - int(questions_asked)
        if to_go <= 0:
            return self.model.serve_index(int(np.argmax(b))), True
        return self.plan.action(b, to_go), False

    def act_batch(self, beliefs: FloatArray, questions_asked: IntArray
                  ) -> tuple[IntArray, npt.NDArray[np.bool_]]:
        """The same for many dialogs at once ([m, n], [m])."""
        to_go = self.model.max_turns - np.asarray(questions_asked)
        forced = to_go <= 0
        acts = self.plan.actions_batch(beliefs, np.maximum(to_go, 1))
        serve0 = self.model.serve_index(0)
        acts = np.where(forced, serve0 + np.argmax(beliefs, axis=1), acts)
        return acts.astype(np.int64), forced

    def value(self, b: FloatArray, questions_asked: int = 0) -> float:
        """The policy's value estimate at belief `b`."""
        return self.plan.value(b, self.model.max_turns - int(questions_asked))


def _policy_explorer(model: DialogModel, alpha: AlphaPolicy, eps: float = 0.2
                     ) -> ExplorePolicy:
    """Exploration along the current policy (the heuristic where it would serve or at random)."""
    heuristic = _explorer(model, eps=1.0 if eps >= 1.0 else 0.3)
    serve0 = model.serve_index(0)

    def explore(beliefs: FloatArray, rng: np.random.Generator) -> IntArray:
        acts = alpha.actions_batch(beliefs)
        other = heuristic(beliefs, rng)
        swap = (acts >= serve0) | (rng.random(len(beliefs)) < eps)
        return np.where(swap, other, acts).astype(np.int64)

    return explore


def compute_policy(
    model: DialogModel,
    rng: np.random.Generator,
    *,
    n_points: int = 250,
    refine_points: int = 250,
    starts: int = 150,
    probe_points: int = 100,
    extra_points: FloatArray | None = None,
    partial_openings: bool = False,
    record_plans: bool = False,
) -> DialogPolicy:
    """Solve the dialog POMDP with finite-horizon PBVI on beliefs reachable from openings.

    The horizon is the model's turn limit (`max_turns` questions). Two rounds: PBVI on
    `n_points` beliefs from heuristic exploration, then on those plus `refine_points` beliefs
    met along the first policy (PBVI's belief expansion).

    Args:
        model: The dialog model (one knowledge-base version; re-run when T^D changes).
        rng: Source of every draw (belief sampling).
        n_points: Size of the first belief set (beyond the start beliefs).
        refine_points: Beliefs added along the first policy (0: one round only).
        starts: Opening beliefs the trajectories start from (the prior and the certain
            beliefs are added).
        probe_points: Fresh beliefs for the error-bound estimate (0 to skip).
        extra_points: [k, n] beliefs added to the belief set of both rounds, for callers that
            will query the policy far from the reachable beliefs (`bench table2`'s random
            beliefs): PBVI's backups are exact only at its points.
        partial_openings: Also start from every partial opening (`partial_opening_beliefs`),
            for people who name fewer slots than the channel model expects (`run`, `chat`; the
            experiments' simulated people follow the model, so they leave it off).
        record_plans: Also keep the plans behind the vectors (`DialogPolicy.plans`), the same
            vectors bit for bit, so `warm_policy` can re-solve from this policy.

    Returns:
        The policy.
    """
    _, b0 = opening_beliefs(model, starts, rng)
    start = np.vstack([model.prior[None, :], b0, np.eye(model.n)])
    if partial_openings:
        start = np.vstack([start, partial_opening_beliefs(model)])
    pomdp = model.pomdp
    h = model.max_turns
    pts = sample_beliefs(pomdp, start, n_points + len(start), rng, depth=h,
                         explore=_explorer(model))
    if extra_points is not None:
        pts = np.unique(np.vstack([pts, np.asarray(extra_points, dtype=np.float64)]), axis=0)
    plans: Plans | None = None
    firsts = np.vstack([model.prior[None, :], start[1 + len(b0) + model.n:], b0])

    def pbvi(points: FloatArray) -> HorizonPolicy:
        nonlocal plans
        if not record_plans:
            return pbvi_horizon(pomdp, points, h)
        solved, plans = pbvi_horizon_recorded(pomdp, points, h, firsts)
        return solved

    plan = pbvi(pts)
    if refine_points > 0:
        more = sample_beliefs(pomdp, start, refine_points + len(start), rng, depth=h,
                              explore=_policy_explorer(model, plan.stages[-1]))
        pts = np.unique(np.vstack([pts, more]), axis=0)
        plan = pbvi(pts)
    eps_b = bound = float("nan")
    if probe_points > 0:
        probe = sample_beliefs(pomdp, start, probe_points, rng, depth=h,
                               explore=_policy_explorer(model, plan.stages[-1]),
                               include_starts=False)
        eps_b = density(pts, probe)
        bound = horizon_bound(pomdp, eps_b, h)
    result = SolveResult(plan.stages[-1], h, True, 0.0, len(pts), eps_b, bound)
    return DialogPolicy(model, plan, result, plans)


def warm_policy(model: DialogModel, previous: DialogPolicy) -> DialogPolicy:
    """Re-solve `model` from `previous` (`assistant.dialog.warm`): no belief sampling.

    `previous` must come from `compute_policy(record_plans=True)` or `warm_policy` on a model
    with the same requests, actions and observations (a knowledge update changes T^D only).

    Raises:
        BadInputError: `previous` kept no plans, or is of another POMDP.
    """
    if previous.plans is None:
        raise BadInputError("warm re-solve: the previous policy kept no plans")
    plan, plans = warm_horizon(model.pomdp, previous.plan, previous.plans)
    old = previous.result
    result = SolveResult(plan.stages[-1], old.stages, True, 0.0, old.n_points, old.density,
                         old.bound)
    return DialogPolicy(model, plan, result, plans)

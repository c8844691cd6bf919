"""The summary-space dialog manager: exact belief over every request, planning on slot features.

After Williams and Young, "Scaling POMDPs for spoken dialog management" (2007). The belief over
the requests stays exact (`scaled_model.update`, the flat model's observation model); the
planner sees only a summary of it whose size does not grow with the vocabulary:

* per slot k the probability ``p_k`` of its most likely value, on a grid of `GRID` points
  between ``1/m_k`` and 1 (denser near 1, where serving is decided);
* the serve profile ``c`` of the most likely request's room: what serving it earns when right
  (``right``), when the room is right but another slot wrong (``same``) and when the room is
  wrong (``other``, the prior-weighted mean over the other rooms): the navigation-aware T^D
  and the moves of the delivery, so a hard room asks for a sharper belief. At most
  `MAX_PROFILES` profiles: beyond that, rooms whose gains (``right - same``, ``right -
  other``) are alike share one, and each room keeps its own level as an offset added to its
  values (a constant added to every serve reward adds itself to every value, `Profiles`), so
  the question values stay in the units of the room's exact serve reward;
* the questions still allowed before the turn limit.

Summary actions: ask slot k, confirm the top value of slot k, serve the top request. Their
summary dynamics assume the slots independent and a slot's other values equally likely: a
general question about slot k hears the top value with ``p r + (1 - p) w`` (r, w: the right
and wrong rates of the channel), moving ``p_k`` to ``p r / (p r + (1 - p) w)``; another value
with the rest, where the heard value or the old top is the new top; nothing with the slot's
own unknown rate (``unknown_of``). A confirmation moves ``p_k`` through ``confirm_accuracy``
likewise. Next values are spread onto the grid by linear interpolation, and finite-horizon
value iteration on ``(p_1, p_2, p_3, c, turns left)`` with the summary serve reward
``p_1 p_2 p_3 right + p_room (1 - p_item p_person) same + (1 - p_room) other`` gives one
Q-table per question action and stage.

At a real belief the manager computes the summary (O(n)) and interpolates the question actions'
Q-values. It serves only when serving beats the best question twice: in the summary model's own
terms (its serve reward at this summary, the units of the Q-values) and exactly (the expected
reward of the best serve, `RoomServe.best_batch`: the request j with the highest
``E_b[R(., serve j)]``, usually the most likely one, but a cheap wrong serve to an easy room may
beat a likely one to a hard room, as the flat POMDP's serve vectors know). The exact test
alone serves too early (92 % of the flat policy's reward on the paper's office at br 0.7, where
the product of marginals understates the joint and the summary's futures look poor; both: 100
%, docs/benchmarks.md). The decision maps back to the
real action (ask slot k, confirm value v, serve request j). At the turn limit it serves the most
likely request, as the flat policy does.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np
import numpy.typing as npt

from assistant.dialog import scaled_model as sm
from assistant.dialog.protocols import RequestSpace
from assistant.dialog.scaled_model import ScaledModel
from speech.protocols import SLOTS, Observation

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
M = TypeVar("M", bound=RequestSpace)

GRID = 16
"""Grid points per slot for the top value's probability (16^3 summary points per profile)."""

MAX_PROFILES = 8
"""Serve profiles planned for; rooms beyond that are grouped by their right-serve reward."""


def slot_grid(m: int) -> FloatArray:
    """The `GRID` top-value probabilities of a slot with `m` values (denser near 1)."""
    u = 1.0 - (1.0 - np.linspace(0.0, 1.0, GRID)) ** 2
    return np.asarray(1.0 / m + (1.0 - 1.0 / m) * u)


def _spread(grid: FloatArray, x: FloatArray) -> tuple[IntArray, FloatArray]:
    """Lower grid index and the weight of the upper one, for linear interpolation."""
    lo = np.clip(np.searchsorted(grid, x, side="right") - 1, 0, grid.size - 2)
    gap = grid[lo + 1] - grid[lo]
    w = np.divide(x - grid[lo], gap, out=np.zeros_like(x), where=gap > 0)
    return lo.astype(np.int64), np.clip(w, 0.0, 1.0)


def _matrix(grid: FloatArray, outcomes: list[tuple[FloatArray, FloatArray]]) -> FloatArray:
    """[B, B] row-stochastic: from grid point i, P(next grid point) over the outcomes."""
    b = grid.size
    out = np.zeros((b, b))
    rows = np.arange(b)
    for prob, nxt in outcomes:
        lo, w = _spread(grid, np.clip(nxt, grid[0], 1.0))
        np.add.at(out, (rows, lo), prob * (1 - w))
        np.add.at(out, (rows, lo + 1), prob * w)
    return np.asarray(out / out.sum(axis=1, keepdims=True), dtype=np.float64)


def ask_matrix(grid: FloatArray, m: int, accuracy: float, unknown: float) -> FloatArray:
    """Summary dynamics of a general question about a slot with `m` values (module doc)."""
    if m == 1:
        return np.eye(grid.size)
    p = grid
    q = (1.0 - p) / (m - 1)
    r = (1.0 - unknown) * accuracy
    w = (1.0 - unknown) * (1.0 - accuracy) / (m - 1)
    top = p * r + (1 - p) * w
    other = q * r + (1 - q) * w                      # one specific other value heard
    new_other = np.maximum(q * r, p * w) / np.maximum(other, 1e-300)
    return _matrix(grid, [(top, p * r / np.maximum(top, 1e-300)),
                          ((m - 1) * other, new_other), (np.full_like(p, unknown), p)])


def confirm_matrix(grid: FloatArray, m: int, accuracy: float, unknown: float) -> FloatArray:
    """Summary dynamics of confirming the top value of a slot with `m` values (module doc)."""
    if m == 1:
        return np.eye(grid.size)
    p = grid
    q = (1.0 - p) / (m - 1)
    h = 1.0 - unknown
    yes = p * accuracy + (1 - p) * (1 - accuracy)
    no = p * (1 - accuracy) + (1 - p) * accuracy
    after_no = np.maximum(p * (1 - accuracy), q * accuracy) / np.maximum(no, 1e-300)
    return _matrix(grid, [(h * yes, p * accuracy / np.maximum(yes, 1e-300)),
                          (h * no, after_no), (np.full_like(p, unknown), p)])


SAMPLED_DIALOGS = 2000
"""Single-slot dialogs simulated per slot to estimate the summary dynamics (`sampled_matrices`)."""

SAMPLED_TURNS = 20
"""Turns of each simulated single-slot dialog after its opening (`sampled_matrices`)."""

PSEUDO_COUNT = 2.0
"""Weight of the analytic dynamics (`ask_matrix`, `confirm_matrix`) in each estimated row: a
grid point the sampled dialogs rarely reach keeps the closed form."""


def _slot_update(b: FloatArray, lik: FloatArray) -> FloatArray:
    post = b * lik
    return np.asarray(post / post.sum(axis=1, keepdims=True))


def _accumulate(counts: FloatArray, grid: FloatArray, before: FloatArray, after: FloatArray
                ) -> None:
    lo, w = _spread(grid, before)
    lo2, w2 = _spread(grid, np.clip(after, grid[0], 1.0))
    for src, ws in ((lo, 1 - w), (lo + 1, w)):
        np.add.at(counts, (src, lo2), ws * (1 - w2))
        np.add.at(counts, (src, lo2 + 1), ws * w2)


def sampled_matrices(grid: FloatArray, prior: FloatArray, accuracy: float, unknown: float,
                     confirm_accuracy: float, confirm_unknown: float, rng: np.random.Generator,
                     dialogs: int = SAMPLED_DIALOGS) -> tuple[FloatArray, FloatArray]:
    """The summary dynamics of one slot (ask, confirm top), estimated as Williams and Young do.

    Simulates `dialogs` dialogs about this slot alone: the truth drawn from the slot's prior
    marginal `prior` ([m]), the opening heard through the general question's channel, then
    `SAMPLED_TURNS` turns of asks and confirmations of the top value in random order, with the exact
    Bayes update of the slot's belief. Every turn counts, for both actions from the same
    belief, the move of the top value's probability between grid points (linear-interpolation
    weights at both ends). Each row is then mixed with the closed form (`PSEUDO_COUNT`), which
    assumes the other values equally likely: the samples know that the doubt usually sits on a
    value or two, so a "no" to the top value often makes the runner-up nearly certain.
    """
    m = prior.size
    if m == 1:
        return np.eye(grid.size), np.eye(grid.size)
    r = (1.0 - unknown) * accuracy
    w = (1.0 - unknown) * (1.0 - accuracy) / (m - 1)
    cols = np.arange(m)

    def hear(truth: IntArray) -> FloatArray:
        u = rng.random(truth.size)
        other = (truth + rng.integers(1, m, truth.size)) % m
        heard = np.where(u < unknown, -1, np.where(
            u < unknown + (1 - unknown) * accuracy, truth, other))
        lik = np.where(cols[None, :] == heard[:, None], r, w)
        return np.where((heard < 0)[:, None], 1.0, lik)

    def confirm(truth: IntArray, top: IntArray) -> FloatArray:
        u = rng.random(truth.size)
        right = top == truth
        yes = np.where(right, u < confirm_accuracy, u >= confirm_accuracy)
        heard = rng.random(truth.size) >= confirm_unknown
        match = cols[None, :] == top[:, None]
        lik = np.where(match == yes[:, None], confirm_accuracy, 1 - confirm_accuracy)
        return np.where(heard[:, None], lik, 1.0)

    truth = rng.choice(m, size=dialogs, p=prior / prior.sum())
    b = _slot_update(np.broadcast_to(prior, (dialogs, m)).copy(), hear(truth))
    counts = (np.zeros((grid.size, grid.size)), np.zeros((grid.size, grid.size)))
    rows = np.arange(dialogs)
    for _ in range(SAMPLED_TURNS):
        top = np.argmax(b, axis=1)
        p = b[rows, top]
        after_ask = _slot_update(b, hear(truth))
        after_confirm = _slot_update(b, confirm(truth, top))
        _accumulate(counts[0], grid, p, after_ask.max(axis=1))
        _accumulate(counts[1], grid, p, after_confirm.max(axis=1))
        b = np.where((rng.random(dialogs) < 0.5)[:, None], after_ask, after_confirm)
    closed = (ask_matrix(grid, m, accuracy, unknown),
              confirm_matrix(grid, m, confirm_accuracy, confirm_unknown))
    out = tuple((c + PSEUDO_COUNT * f) / (c.sum(axis=1, keepdims=True) + PSEUDO_COUNT)
                for c, f in zip(counts, closed, strict=True))
    return np.asarray(out[0]), np.asarray(out[1])


@dataclass(frozen=True, slots=True)
class Profiles:
    """Serve profiles: per profile (right, same-room wrong, other-room wrong) rewards.

    Adding a constant to all three rewards of a profile adds it to every summary value (the
    summary dynamics are row-stochastic and every dialog ends in a serve), so a room is planned
    with the profile of its group shifted by `offset`: exact for a room whose gains
    (``right - same``, ``right - other``) are its group's.
    """

    of_room: IntArray
    """[R]: each room's profile."""
    rewards: FloatArray
    """[C, 3]: right, same, other."""
    offset: FloatArray
    """[R]: each room's right-serve reward minus its profile's (0 where a room has its own)."""


def _cluster(gains: FloatArray, k: int, rounds: int = 50) -> IntArray:
    """Deterministic k-means of the rows of `gains` ([R, 2]) into `k` groups (labels [R]).

    Starts from the rows at the quantiles of their sum; an emptied group keeps its centre.
    """
    order = np.argsort(gains.sum(axis=1), kind="stable")
    centres = gains[order[np.linspace(0, len(order) - 1, k).round().astype(np.int64)]].copy()
    labels = np.zeros(len(gains), dtype=np.int64)
    for _ in range(rounds):
        dist = ((gains[:, None, :] - centres[None, :, :]) ** 2).sum(axis=2)
        new = np.argmin(dist, axis=1).astype(np.int64)
        for c in range(k):
            if np.any(new == c):
                centres[c] = gains[new == c].mean(axis=0)
        if np.array_equal(new, labels):
            break
        labels = new
    return labels


def serve_profiles(space: ScaledModel, limit: int = MAX_PROFILES) -> Profiles:
    """One profile per room; beyond `limit` rooms, rooms with alike gains share one.

    What a serve decision weighs is what being right gains over a wrong serve in the same room
    and in another room; the level of the rewards only shifts every value (`Profiles`). So
    rooms are grouped by those two gains (`_cluster`), and each keeps its own level as an
    offset: a hard room (low P^N, a low right-serve reward) is not planned at the level of
    easier rooms that happen to share its group.
    """
    serve = space.serve
    n_rooms = serve.wrong.shape[0]
    room_prior = np.bincount(serve.room_of, weights=space.prior, minlength=n_rooms)
    per_room = np.zeros((n_rooms, 3))
    for r in range(n_rooms):
        js = serve.room_of == r
        right = float(serve.right[js].mean()) if js.any() else 0.0
        w = room_prior.copy()
        w[r] = 0.0
        other = float(w @ serve.wrong[:, r] / w.sum()) if w.sum() > 0 else serve.wrong[r, r]
        per_room[r] = (right, serve.wrong[r, r], other)
    if n_rooms <= limit:
        return Profiles(np.arange(n_rooms, dtype=np.int64), per_room, np.zeros(n_rooms))
    gains = per_room[:, :1] - per_room[:, 1:]                      # [R, 2]
    labels = _cluster(gains, limit)
    used = np.unique(labels)
    of_room = np.searchsorted(used, labels).astype(np.int64)
    rewards = np.array([per_room[of_room == c].mean(axis=0) for c in range(used.size)])
    offset = per_room[:, 0] - rewards[of_room, 0]
    return Profiles(of_room, rewards, np.asarray(offset, dtype=np.float64))


@dataclass(frozen=True, slots=True)
class SummaryPlan:
    """Q-tables of the question actions: q[t - 1][a, i_item, i_room, i_person, c]."""

    grids: tuple[FloatArray, FloatArray, FloatArray]
    q: FloatArray
    """[H, 6, B, B, B, C]: asks (slots in order), then confirmations of the top value."""
    profiles: Profiles


def solve_summary(space: ScaledModel, rng: np.random.Generator) -> SummaryPlan:
    """Finite-horizon value iteration in the summary space (module docstring).

    `rng` draws the single-slot dialogs of `sampled_matrices`.
    """
    p = space.params
    sizes = [len(v) for v in space.values]
    grids = tuple(slot_grid(m) for m in sizes)
    marginals = [sm.grouped(space.prior[None, :], space.value_index[:, k], m)[0]
                 for k, m in enumerate(sizes)]
    sampled = [sampled_matrices(g, marg, p.accuracy_of(s), p.unknown_of(s),
                                p.confirm_accuracy, p.confirm_unknown, rng)
               for g, marg, s in zip(grids, marginals, SLOTS, strict=True)]
    mats = [a for a, _ in sampled] + [c for _, c in sampled]
    costs = [space.ask_cost] * 3 + [space.confirm_cost] * 3
    prof = serve_profiles(space)
    pi, pr, pp = np.meshgrid(*grids, indexing="ij")
    right, same, other = (prof.rewards[:, k] for k in range(3))
    correct = (pi * pr * pp)[..., None]
    serve = (correct * right + (pr * (1 - pi * pp))[..., None] * same
             + (1 - pr)[..., None] * other)                          # [B, B, B, C]
    h = space.max_turns
    q = np.empty((h, 6, *serve.shape))
    v = serve
    for t in range(h):
        for a in range(6):
            axis = a % 3
            moved = np.moveaxis(np.tensordot(mats[a], v, axes=([1], [axis])), 0, axis)
            q[t, a] = moved - costs[a]
        v = np.maximum(serve, q[t].max(axis=0))
    return SummaryPlan((grids[0], grids[1], grids[2]), q, prof)


def summary_serve(profiles: Profiles, top: FloatArray, profile: IntArray) -> FloatArray:
    """The summary model's serve reward at summaries `top` ([m, 3]) and `profile` ([m])."""
    right, same, other = (profiles.rewards[profile, k] for k in range(3))
    pi, pr, pp = top[:, 0], top[:, 1], top[:, 2]
    return np.asarray(pi * pr * pp * right + pr * (1 - pi * pp) * same + (1 - pr) * other)


def _interp(plan: SummaryPlan, stage: IntArray, top: FloatArray, profile: IntArray
            ) -> FloatArray:
    """[m, 6] question Q-values at summaries `top` ([m, 3]) with `stage` turns left ([m])."""
    m = top.shape[0]
    los, ws = zip(*(_spread(g, top[:, k]) for k, g in enumerate(plan.grids)), strict=True)
    if m == 1:  # the runtime's one dialog: one [6, 2, 2, 2] block, no per-corner gathers
        i, j, k = (int(lo[0]) for lo in los)
        block = plan.q[int(stage[0]) - 1, :, i:i + 2, j:j + 2, k:k + 2, int(profile[0])]
        w = [np.array([1.0 - wk[0], wk[0]]) for wk in ws]
        return np.asarray(np.einsum("aijk,i,j,k->a", block, w[0], w[1], w[2])[None, :])
    out = np.zeros((m, 6))
    for corner in range(8):
        bits = [(corner >> k) & 1 for k in range(3)]
        weight = np.ones(m)
        idx = []
        for k in range(3):
            weight = weight * (ws[k] if bits[k] else 1 - ws[k])
            idx.append(los[k] + bits[k])
        out += weight[:, None] * plan.q[stage - 1, :, idx[0], idx[1], idx[2], profile]
    return out


@dataclass(frozen=True, slots=True)
class ScaledPolicy(Generic[M]):
    """A solved summary plan acting on exact beliefs over `model`'s requests."""

    model: M
    """The model the runtime and the experiments see (a `ScaledModel`, or a flat
    `DialogModel` whose experiments simulate through its arrays)."""
    space: ScaledModel
    """The same requests in O(n) form (what the planner and the belief update use)."""
    plan: SummaryPlan

    def update(self, b: FloatArray, action: int, obs: Observation) -> FloatArray:
        """Bayes' rule for one answer (`scaled_model.update`)."""
        return sm.update(b, action, obs, self.space)

    def act(self, b: FloatArray, questions_asked: int) -> tuple[int, bool]:
        """(action index, truncated) for belief `b` after `questions_asked` questions."""
        acts, forced = self.act_batch(np.asarray(b, dtype=np.float64)[None, :],
                                      np.array([questions_asked], dtype=np.int64))
        return int(acts[0]), bool(forced[0])

    def summary_of(self, beliefs: FloatArray) -> tuple[FloatArray, IntArray]:
        """Per belief the top value's probability and index per slot ([m, 3] each)."""
        m = beliefs.shape[0]
        top = np.zeros((m, 3))
        arg = np.zeros((m, 3), dtype=np.int64)
        for k, vals in enumerate(self.space.values):
            marg = sm.grouped(beliefs, self.space.value_index[:, k], len(vals))
            arg[:, k] = np.argmax(marg, axis=1)
            top[:, k] = marg[np.arange(m), arg[:, k]]
        return top, arg

    def act_batch(self, beliefs: FloatArray, questions_asked: IntArray
                  ) -> tuple[IntArray, npt.NDArray[np.bool_]]:
        """Actions for m beliefs ([m, n]) after `questions_asked` ([m]) questions."""
        space = self.space
        to_go = space.max_turns - np.asarray(questions_asked, dtype=np.int64)
        forced = to_go <= 0
        best = np.argmax(beliefs, axis=1).astype(np.int64)
        serve_act = space.serve_index(0) + best
        live = np.flatnonzero(~forced)
        acts = serve_act.copy()
        if live.size:
            b = beliefs[live]
            top, arg = self.summary_of(b)
            room = space.serve.room_of[best[live]]
            profile = self.plan.profiles.of_room[room]
            shift = self.plan.profiles.offset[room]
            q = _interp(self.plan, to_go[live], top, profile) + shift[:, None]
            serve_j, serve_value = space.serve.best_batch(b)
            serve_act[live] = space.serve_index(0) + serve_j
            choice = np.argmax(q, axis=1)
            # serve only when it beats the best question both in the summary model's own
            # terms (the Q-values' units) and exactly (`RoomServe.best_batch`)
            own = summary_serve(self.plan.profiles, top, profile) + shift
            ask = q[np.arange(live.size), choice] > np.minimum(serve_value, own)
            offsets = np.cumsum([0, *(len(v) for v in space.values)])[:3]
            slot = choice % 3
            question = np.where(choice < 3, slot,
                                3 + offsets[slot] + arg[np.arange(live.size), slot])
            acts[live] = np.where(ask, question, serve_act[live])
        return acts.astype(np.int64), forced


def solve(model: M, space: ScaledModel, rng: np.random.Generator | None = None
          ) -> ScaledPolicy[M]:
    """Plan for `space` and act on `model` (the same requests and action layout).

    `rng`: the draws of the sampled summary dynamics (default: seed 0, so the same model gives
    the same policy).
    """
    rng = np.random.default_rng(0) if rng is None else rng
    return ScaledPolicy(model, space, solve_summary(space, rng))

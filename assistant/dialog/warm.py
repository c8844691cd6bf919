"""Warm re-solves of the dialog policy: the previous policy's plans re-valued on the new model.

A knowledge update changes only T^D, the serve rewards; the questions, the observation model
and the reachable beliefs stay. Every alpha vector of a finite-horizon PBVI solution is the
value of a conditional plan: an action and, per observation it may bring, the vector of the
stage before that the plan continues with. `pbvi_horizon_recorded` is `finite.pbvi_horizon`
(the same arithmetic, so the same vectors bit for bit) that also keeps those plans
(`Plans`). `warm_horizon` then re-solves a changed model without sampling beliefs or backing
up every point:

1. stage 0 is the new serve rewards; at stage t every previous plan is re-valued exactly on
   the new model against the new stage t-1 (a plan's vector is linear in its children's, so
   this costs a gather, not a search): each is the true value of a plan the robot can follow,
   so the set stays a lower bound of V*;
2. point-based backups at `WARM_BACKUP_POINTS` beliefs, half of them the first start beliefs
   (the prior, then the partial and sampled openings), half spread over the previous belief
   points, add vectors where the new rewards make another action better;
3. vectors that are best at no previous belief point are pruned (dominated on B), and the
   plans of the survivors are kept for the next warm re-solve.

`benchmarks/bench_dialog.py` prints the warm time, the cold time and the value gap between the
two on a fixed probe set. The experiments never use this module: their cold solves are
untouched.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from assistant.dialog.finite import HorizonPolicy
from assistant.dialog.solver import (
    AlphaPolicy,
    Pomdp,
    _backup_children,
    _prepare,
    _unique,
)
from bus.errors import BadInputError

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

WARM_BACKUP_POINTS = 96
"""Belief points backed up per stage in a warm re-solve (half start beliefs, half spread over
the previous points): about a tenth of the runtime's 900, so a tenth of a cold stage's work."""


@dataclass(frozen=True, slots=True)
class Plans:
    """The conditional plans behind a `HorizonPolicy`'s vectors, stage by stage."""

    children: tuple[IntArray, ...]
    """children[t] ([K_t, P], t >= 1): per vector of stage t and (action, observation) pair,
    the vector of stage t - 1 it continues with (only its action's pairs matter)."""
    points: FloatArray
    """[m, n]: the belief points the policy was solved on (a warm re-solve prunes on them)."""
    starts: FloatArray
    """[k, n]: the start beliefs, the prior first (a warm re-solve backs up the first ones)."""


def _keep(alphas: FloatArray, acts: IntArray, children: IntArray, beliefs: FloatArray
          ) -> tuple[FloatArray, IntArray, IntArray]:
    """`solver._unique`, then only the vectors best somewhere on `beliefs` (as pbvi_horizon)."""
    _, idx = np.unique(np.round(alphas, 9), axis=0, return_index=True)
    idx = np.sort(idx)
    alphas, acts, children = alphas[idx], acts[idx], children[idx]
    used = np.unique(np.argmax(beliefs @ alphas.T, axis=1))
    return alphas[used], acts[used], children[used]


def pbvi_horizon_recorded(pomdp: Pomdp, beliefs: FloatArray, horizon: int,
                          starts: FloatArray | None = None, *, batch: int = 256
                          ) -> tuple[HorizonPolicy, Plans]:
    """`finite.pbvi_horizon` (the same vectors, bit for bit) with the plans behind them."""
    prep = _prepare(pomdp)
    if prep.ending.size == 0:
        raise BadInputError("finite-horizon PBVI needs actions that end the episode")
    n_pairs = prep.pair_matrix.shape[0]
    stages = [AlphaPolicy(*_unique(prep.reward[prep.ending].copy(), prep.ending.copy()))]
    children: list[IntArray] = [np.zeros((len(stages[0].alphas), n_pairs), dtype=np.int64)]
    for _ in range(int(horizon)):
        cur = stages[-1]
        gam = np.einsum("pst,kt->pks", prep.pair_matrix, cur.alphas)
        parts = [_backup_children(beliefs[lo:lo + batch], gam, prep, cur.alphas)
                 for lo in range(0, len(beliefs), batch)]
        alphas, acts, kids = _keep(np.vstack([p[0] for p in parts]),
                                   np.concatenate([p[1] for p in parts]),
                                   np.vstack([p[2] for p in parts]), beliefs)
        stages.append(AlphaPolicy(alphas, acts))
        children.append(kids)
    return HorizonPolicy(tuple(stages)), Plans(
        tuple(children), beliefs, beliefs[:1] if starts is None else starts)


def _select(alphas: FloatArray, beliefs: FloatArray) -> tuple[IntArray, IntArray]:
    """The rows `_keep` keeps, in its order, and per row the kept row standing for it.

    A row stands for itself if kept; a duplicate for its kept twin; any other row for the kept
    vector that falls least below it anywhere.
    """
    _, idx, inverse = np.unique(np.round(alphas, 9), axis=0, return_index=True,
                                return_inverse=True)
    order = np.argsort(idx)
    idx = idx[order]
    used = np.unique(np.argmax(beliefs @ alphas[idx].T, axis=1))
    kept = np.asarray(idx[used], dtype=np.int64)
    # unique row u (np.unique's order) -> position among `idx` -> position among `kept`
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    position = np.full(idx.size, -1, dtype=np.int64)
    position[used] = np.arange(used.size)
    out = position[rank[inverse.reshape(-1)]]
    lost = np.flatnonzero(out < 0)
    if lost.size:
        distinct, back = np.unique(inverse.reshape(-1)[lost], return_inverse=True)
        rows = idx[rank[distinct]]
        gap = np.min(alphas[kept][None, :, :] - alphas[rows][:, None, :], axis=2)
        out[lost] = np.argmax(gap, axis=1)[back.reshape(-1)]
    return kept, out


def warm_horizon(pomdp: Pomdp, previous: HorizonPolicy, plans: Plans,
                 backup_points: int = WARM_BACKUP_POINTS) -> tuple[HorizonPolicy, Plans]:
    """Re-solve a POMDP whose rewards changed, from the previous solution (module docstring).

    A previous plan whose child was pruned continues with the kept vector that falls least
    below that child anywhere (`_select`); its vector is then re-valued with that child,
    so every vector stays the exact value of a plan the robot can follow.

    Args:
        pomdp: The new POMDP: the same states, actions and observations as the previous one.
        previous: The previous solution.
        plans: Its plans (`pbvi_horizon_recorded` or an earlier `warm_horizon`).
        backup_points: Points backed up per stage (the start beliefs first).

    Raises:
        BadInputError: The POMDP does not fit the previous solution's shapes.
    """
    prep = _prepare(pomdp)
    beliefs = plans.points
    n_pairs = prep.pair_matrix.shape[0]
    if (beliefs.shape[1] != prep.reward.shape[1] or len(plans.children) != len(previous.stages)
            or plans.children[-1].shape[1] != n_pairs):
        raise BadInputError("warm re-solve: the previous policy is of another POMDP")
    firsts = plans.starts[:backup_points // 2]
    stride = max(1, -(-len(beliefs) // max(1, backup_points - len(firsts))))
    subset = np.vstack([firsts, beliefs[::stride]])[:backup_points]
    beliefs = np.vstack([beliefs, subset])  # a vector new at a start belief is kept
    loop_of = np.full(prep.reward.shape[0], -1, dtype=np.int64)
    loop_of[prep.looping] = np.arange(prep.looping.size)
    pair_loop = np.repeat(np.arange(prep.looping.size),
                          np.diff(np.append(prep.pair_start, n_pairs)))
    alphas0, acts0 = _unique(prep.reward[prep.ending].copy(), prep.ending.copy())
    stages = [AlphaPolicy(alphas0, acts0)]
    children: list[IntArray] = [np.zeros((len(alphas0), n_pairs), dtype=np.int64)]
    # stage 0 is rebuilt from the same ending actions: old index i is new index i
    moved = np.arange(len(previous.stages[0].alphas), dtype=np.int64)
    for t in range(1, len(previous.stages)):
        cur = stages[-1]
        gam = np.matmul(prep.pair_matrix, cur.alphas.T).transpose(0, 2, 1)  # [P, K, n]
        old_acts = previous.stages[t].actions
        old_kids = moved[np.minimum(plans.children[t], moved.size - 1)]
        mask = (pair_loop[None, :] == loop_of[old_acts][:, None]).astype(np.float64)
        picked = gam[np.arange(n_pairs)[None, :], old_kids]              # [K_old, P, n]
        revalued = prep.reward[old_acts] + prep.gamma * np.einsum("kp,kpn->kn", mask, picked)
        new_a, new_u, new_c = _backup_children(subset, gam, prep, cur.alphas)
        cand = np.vstack([revalued, new_a])
        acts = np.concatenate([old_acts, new_u])
        kids = np.vstack([old_kids, new_c])
        kept, standing = _select(cand, beliefs)
        moved = standing[:len(old_acts)]
        stages.append(AlphaPolicy(cand[kept], acts[kept]))
        children.append(kids[kept])
    return HorizonPolicy(tuple(stages)), Plans(tuple(children), plans.points, plans.starts)

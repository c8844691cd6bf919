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
3. going back down, a stage keeps the vectors best at some previous belief point and every
   vector a kept plan of the stage above continues with. Pruning a child instead would cut
   that plan short: it would have to continue with a worse vector, and such losses,
   compounded over 20 stages, widen the gap to a cold solve from 0.4 % of the value range to
   2.3 % (`bench_dialog.py --runtime-only`). The plans of the survivors are kept for the next
   re-solve.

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


def _twins(alphas: FloatArray) -> tuple[IntArray, IntArray]:
    """The first row of each distinct vector (in row order), and per row its first twin's rank."""
    _, idx, inverse = np.unique(np.round(alphas, 9), axis=0, return_index=True,
                                return_inverse=True)
    order = np.argsort(idx)
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    return np.asarray(idx[order], dtype=np.int64), rank[inverse.reshape(-1)]


def _keep(alphas: FloatArray, acts: IntArray, children: IntArray, beliefs: FloatArray
          ) -> tuple[FloatArray, IntArray, IntArray]:
    """`solver._unique`, then only the vectors best somewhere on `beliefs` (as pbvi_horizon)."""
    idx, _ = _twins(alphas)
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


def warm_horizon(pomdp: Pomdp, previous: HorizonPolicy, plans: Plans,
                 backup_points: int = WARM_BACKUP_POINTS) -> tuple[HorizonPolicy, Plans]:
    """Re-solve a POMDP whose rewards changed, from the previous solution (module docstring).

    Two passes. Up the stages, every previous plan is re-valued against the new stage below
    (its children are kept, so nothing is lost) and the backups are added; exact twins are
    merged. Down the stages, a stage keeps the vectors best at some belief and every child the
    kept vectors of the stage above continue with (on their action's observations): pruning
    then never cuts a plan short, so every kept vector is the exact value of a plan the robot
    can follow, and the previous plans' values stay reachable.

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
    alphas0, acts0 = _unique(prep.reward[prep.ending].copy(), prep.ending.copy())
    alphas, acts = [alphas0], [acts0]
    kids: list[IntArray] = [np.zeros((len(alphas0), n_pairs), dtype=np.int64)]
    # stage 0 is rebuilt from the same ending actions: old index i is new index i
    moved = np.arange(len(previous.stages[0].alphas), dtype=np.int64)
    for t in range(1, len(previous.stages)):
        gam = np.matmul(prep.pair_matrix, alphas[-1].T).transpose(0, 2, 1)  # [P, K, n]
        old_acts = previous.stages[t].actions
        old_kids = moved[plans.children[t]]
        mask = (prep.pair_action[None, :] == old_acts[:, None]).astype(np.float64)
        picked = gam[np.arange(n_pairs)[None, :], old_kids]              # [K_old, P, n]
        revalued = prep.reward[old_acts] + prep.gamma * np.einsum("kp,kpn->kn", mask, picked)
        new_a, new_u, new_c = _backup_children(subset, gam, prep, alphas[-1])
        cand = np.vstack([revalued, new_a])
        first, twin = _twins(cand)
        moved = twin[:len(old_acts)]
        alphas.append(cand[first])
        acts.append(np.concatenate([old_acts, new_u])[first])
        kids.append(np.vstack([old_kids, new_c])[first])
    keep = [np.arange(len(alphas0), dtype=np.int64)] * len(alphas)
    needed = np.zeros(len(alphas[-1]), dtype=bool)
    for t in range(len(alphas) - 1, 0, -1):
        needed[np.argmax(beliefs @ alphas[t].T, axis=1)] = True
        keep[t] = np.flatnonzero(needed)
        own = prep.pair_action[None, :] == acts[t][keep[t]][:, None]
        needed = np.zeros(len(alphas[t - 1]), dtype=bool)
        needed[kids[t][keep[t]][own]] = True
    stages = [AlphaPolicy(alphas0, acts0)]
    children = [kids[0]]
    for t in range(1, len(alphas)):
        below = np.zeros(len(alphas[t - 1]), dtype=np.int64)
        below[keep[t - 1]] = np.arange(keep[t - 1].size)
        stages.append(AlphaPolicy(alphas[t][keep[t]], acts[t][keep[t]]))
        children.append(below[kids[t][keep[t]]])
    return HorizonPolicy(tuple(stages)), Plans(tuple(children), plans.points, plans.starts)

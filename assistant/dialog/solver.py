"""A point-based POMDP solver (Perseus, vectorised with numpy) for discrete POMDPs.

The solver is generic: it takes a `Pomdp` (transition, observation and reward arrays, discount,
terminal mask, and which observations each action can produce) and returns an `AlphaPolicy`, a
set of alpha vectors each labelled with an action. Terminal states are absorbing with zero
reward, so alpha vectors live on the non-terminal states only and an action that always ends the
episode (``serve``) has the exact alpha vector ``R(., a)``.

Algorithm: randomised point-based value iteration (Perseus; Spaan and Vlassis, JAIR 2005) over a
fixed set `B` of reachable beliefs, started from the blind-policy lower bound. Each stage backs
up (in vectorised batches) randomly chosen points of `B` until every point's value has improved
or stayed, so the value function never decreases on `B` and stays a lower bound of `V*`.

Error bound (Pineau, Gordon and Thrun, IJCAI 2003, Theorem 1; it carries over to Perseus, whose
stages are point-based backups on the same `B`): with the belief-set density
``eps_B = max_{b' in reachable} min_{b in B} ||b - b'||_1``, the point-based fixed point
satisfies ``||V_B - V*||_inf <= (R_max - R_min) * eps_B / (1 - gamma)**2``. `SolveResult.bound`
reports this with `eps_B` estimated on fresh reachable beliefs (so it is an estimate, not a
certificate, and for gamma near 1 it is loose); the residual of the last stage is reported too.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from assistant.dialog.points import ExplorePolicy, density, sample_beliefs
from bus.errors import BadInputError

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True, slots=True)
class Pomdp:
    """A discrete POMDP as arrays (A actions, S states, O observations)."""

    transition: FloatArray
    """[A, S, S]: T(s' | s, a)."""
    observation: FloatArray
    """[A, S, O]: O(o | s', a), the observation after reaching s'."""
    reward: FloatArray
    """[A, S]: expected immediate reward R(s, a)."""
    gamma: float
    terminal: npt.NDArray[np.bool_]
    """[S]: absorbing zero-reward states (episode over)."""
    obs_mask: npt.NDArray[np.bool_]
    """[A, O]: observations action a can produce (the others are skipped in backups)."""

    @property
    def live(self) -> IntArray:
        """Indices of the non-terminal states (the alpha vectors' coordinates)."""
        return np.flatnonzero(~self.terminal)


@dataclass(frozen=True, slots=True)
class AlphaPolicy:
    """A piecewise-linear value function over non-terminal states; each vector has an action."""

    alphas: FloatArray
    """[K, n]: alpha vectors over the non-terminal states."""
    actions: IntArray
    """[K]: the action of each vector."""

    def value(self, belief: FloatArray) -> float:
        """V(b) = max_k alpha_k . b."""
        return float(np.max(self.alphas @ belief))

    def action(self, belief: FloatArray) -> int:
        """The action of the best vector at `belief` ([n], over non-terminal states)."""
        return int(self.actions[int(np.argmax(self.alphas @ belief))])

    def actions_batch(self, beliefs: FloatArray) -> IntArray:
        """Actions for many beliefs at once ([m, n] -> [m])."""
        return np.asarray(self.actions[np.argmax(beliefs @ self.alphas.T, axis=1)],
                          dtype=np.int64)


@dataclass(frozen=True, slots=True)
class SolveResult:
    """A solved POMDP and what the solver knows about its quality."""

    policy: AlphaPolicy
    stages: int
    converged: bool
    residual: float
    """Largest change of V on the belief set in the last stage."""
    n_points: int
    density: float
    """Estimated eps_B (max L1 distance of a fresh reachable belief to the set)."""
    bound: float
    """(R_max - R_min) * eps_B / (1 - gamma)^2 (inf when gamma == 1)."""


@dataclass(frozen=True, slots=True)
class _Backup:
    """Per-(action, observation) matrices of the live part of the POMDP."""

    pair_matrix: FloatArray
    """[P, n, n]: T(s'|s,a) O(o|s',a) over live states, one per (a, o) pair."""
    pair_action: IntArray
    """[P]: the action of each pair."""
    looping: IntArray
    """Actions that can stay live (they get pairs, contiguously, in this order)."""
    pair_start: IntArray
    """[len(looping)]: index of each looping action's first pair."""
    ending: IntArray
    """Actions that always end the episode (alpha = R)."""
    reward: FloatArray
    """[A, n]."""
    gamma: float
    groups: tuple[tuple[IntArray, FloatArray | None, FloatArray, FloatArray], ...] = ()
    """Pairs sharing one transition matrix, in factored form: (representative rows, T or None
    for the identity, coefficients C [R_g, r], basis U [r, n]) with O(o_p | .) = (C U)[row]. A
    dialog's questions all keep the state and their observation vectors span few dimensions (a
    constant and one indicator per slot value), so b . M_p alpha_k costs r, not P_g, products."""
    rep_row: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    """[P]: the representative row of each pair (proportional observation vectors share one)."""
    n_rows: int = 0


def _factor_groups(mats_t: list[FloatArray], obs_vecs: list[FloatArray]
                   ) -> tuple[tuple[tuple[IntArray, FloatArray | None, FloatArray, FloatArray],
                                    ...], IntArray]:
    """Group pairs by transition matrix and factor each group's observation vectors (SVD).

    Pairs of one group whose observation vectors are proportional (e.g. every question's
    ``unknown``, whose probability does not depend on the state) pick the same best vector, so
    only one representative per class is evaluated.

    Returns:
        The groups (representative rows only) and, per pair, the row of its representative.
    """
    groups: list[tuple[IntArray, FloatArray | None, FloatArray, FloatArray]] = []
    seen: list[tuple[FloatArray, list[int]]] = []
    for p, t in enumerate(mats_t):
        for ref, members in seen:
            if ref.shape == t.shape and np.array_equal(ref, t):
                members.append(p)
                break
        else:
            seen.append((t, [p]))
    rep_row = np.zeros(len(mats_t), dtype=np.int64)
    row = 0
    for t, members in seen:
        o = np.array([obs_vecs[p] for p in members])                 # [P_g, n]
        scaled = np.round(o / np.max(np.abs(o), axis=1, keepdims=True), 10)
        _, first, inverse = np.unique(scaled, axis=0, return_index=True, return_inverse=True)
        reps = np.sort(first)
        position = {int(r): i for i, r in enumerate(reps)}
        for j, p in enumerate(members):
            rep_row[p] = row + position[int(first[inverse.reshape(-1)[j]])]
        o = o[reps]
        u_, sv, vt = np.linalg.svd(o, full_matrices=False)
        r = int(np.sum(sv > sv[0] * 1e-10)) if sv.size else 0
        coef, basis = u_[:, :r] * sv[:r], vt[:r]
        ident = t.shape[0] == t.shape[1] and np.array_equal(t, np.eye(t.shape[0]))
        rows = np.arange(row, row + reps.size, dtype=np.int64)
        groups.append((rows, None if ident else t, coef, basis))
        row += reps.size
    return tuple(groups), rep_row


def _prepare(pomdp: Pomdp) -> _Backup:
    live = pomdp.live
    if live.size == 0:
        raise BadInputError("POMDP: every state is terminal")
    t_live = pomdp.transition[:, live][:, :, live]
    mats, acts, mats_t, obs_vecs = [], [], [], []
    n_act = pomdp.transition.shape[0]
    looping = [a for a in range(n_act) if np.any(t_live[a] > 0)]
    for a in looping:
        for o in np.flatnonzero(pomdp.obs_mask[a]):
            m = t_live[a] * pomdp.observation[a, live, o][None, :]
            if np.any(m > 0):
                mats.append(m)
                acts.append(a)
                mats_t.append(t_live[a])
                obs_vecs.append(pomdp.observation[a, live, o])
    looping = [a for a in looping if a in acts]
    ending = [a for a in range(n_act) if a not in looping]
    starts = [acts.index(a) for a in looping]
    groups, rep_row = _factor_groups(mats_t, obs_vecs)
    n = live.size
    return _Backup(
        pair_matrix=np.array(mats).reshape(len(mats), n, n),
        pair_action=np.array(acts, dtype=np.int64),
        looping=np.array(looping, dtype=np.int64),
        pair_start=np.array(starts, dtype=np.int64),
        ending=np.array(ending, dtype=np.int64),
        reward=pomdp.reward[:, live],
        gamma=float(pomdp.gamma),
        groups=groups,
        rep_row=rep_row,
        n_rows=int(rep_row.max()) + 1 if rep_row.size else 0,
    )


def _blind_vectors(pomdp: Pomdp, prep: _Backup) -> tuple[FloatArray, IntArray]:
    """Values of "always do a" (a valid lower bound of V*), where they are finite."""
    live = pomdp.live
    n = live.size
    vecs, acts = [], []
    for a in range(pomdp.transition.shape[0]):
        t = pomdp.transition[a][np.ix_(live, live)]
        lhs = np.eye(n) - prep.gamma * t
        if np.linalg.cond(lhs) > 1e10:
            continue
        vecs.append(np.linalg.solve(lhs, prep.reward[a]))
        acts.append(a)
    if not vecs:
        raise BadInputError("POMDP: no action has a finite blind value (gamma = 1 with no "
                            "terminating action)")
    return np.array(vecs), np.array(acts, dtype=np.int64)


def _pair_values(beliefs: FloatArray, alphas: FloatArray, prep: _Backup
                 ) -> npt.NDArray[np.float32]:
    """B . g_{a,o,k} per representative pair, belief and vector, [R, m, K] (factored groups).

    Computed in float32: the values only choose the best vector per pair (the vectors
    themselves stay float64).
    """
    m, n = beliefs.shape
    k = alphas.shape[0]
    out = np.empty((prep.n_rows, m, k), dtype=np.float32)
    b32, a32 = beliefs.astype(np.float32), alphas.T.astype(np.float32)
    for idx, t, coef, basis in prep.groups:
        c = b32 if t is None else b32 @ t.astype(np.float32)
        r = basis.shape[0]
        w = ((c[:, None, :] * basis[None, :, :].astype(np.float32)).reshape(m * r, n) @ a32)
        w = w.reshape(m, r, k).transpose(1, 0, 2).reshape(r, m * k)
        out[idx] = (coef.astype(np.float32) @ w).reshape(idx.size, m, k)
    return out


def _backup(beliefs: FloatArray, gam: FloatArray, prep: _Backup,
            alphas: FloatArray) -> tuple[FloatArray, IntArray]:
    """Point-based backups of many beliefs at once against precomputed g_{a,o} vectors.

    Args:
        beliefs: [m, n] beliefs over live states.
        gam: [P, K, n] g_{a,o,k} = sum_s' T(s'|s,a) O(o|s',a) alpha_k(s').
        prep: The prepared POMDP.
        alphas: [K, n] the vectors `gam` was computed from.

    Returns:
        The backed-up alpha vector [m, n] and its action [m] at each belief.
    """
    vectors, acts, _ = _backup_children(beliefs, gam, prep, alphas)
    return vectors, acts


def _backup_children(beliefs: FloatArray, gam: FloatArray, prep: _Backup, alphas: FloatArray
                     ) -> tuple[FloatArray, IntArray, IntArray]:
    """`_backup`, also returning each new vector's children.

    The children [m, P] are, per belief and (action, observation) pair, the index into
    `alphas` the new vector continues with: the plans a warm re-solve re-values
    (`assistant.dialog.warm`).
    """
    m, n = beliefs.shape
    n_pairs = gam.shape[0]
    n_act = prep.reward.shape[0]
    cand = np.broadcast_to(prep.reward, (m, n_act, n)).copy()
    best = np.zeros((m, n_pairs), dtype=np.int64)
    if n_pairs:
        best = np.argmax(_pair_values(beliefs, alphas, prep), axis=2).T[:, prep.rep_row]
        chosen = gam[np.arange(n_pairs)[None, :], best]          # [m, P, n]
        summed = np.add.reduceat(chosen, prep.pair_start, axis=1)   # [m, looping, n]
        cand[:, prep.looping] += prep.gamma * summed
    values = np.einsum("mn,man->ma", beliefs, cand)
    act = np.argmax(values, axis=1)
    return cand[np.arange(m), act], act.astype(np.int64), best


def _unique(alphas: FloatArray, actions: IntArray) -> tuple[FloatArray, IntArray]:
    _, idx = np.unique(np.round(alphas, 9), axis=0, return_index=True)
    idx = np.sort(idx)
    return alphas[idx], actions[idx]


def perseus(
    pomdp: Pomdp,
    beliefs: FloatArray,
    rng: np.random.Generator,
    *,
    max_stages: int = 300,
    tol: float = 1e-4,
    batch: int = 64,
    init: AlphaPolicy | None = None,
) -> tuple[AlphaPolicy, int, bool, float]:
    """Run Perseus stages on a belief set until V changes by less than `tol` on it.

    Args:
        pomdp: The POMDP.
        beliefs: [m, n] belief points over the live states.
        rng: Chooses which points to back up.
        max_stages: Upper limit on stages.
        tol: Convergence threshold on max_b |V'(b) - V(b)|.
        batch: Points backed up together.
        init: A starting value function (must be a lower bound, e.g. a previous solution of a
            POMDP with the same states); the blind-policy vectors are always added.

    Returns:
        (policy, stages run, converged, last residual).
    """
    prep = _prepare(pomdp)
    alphas, acts = _blind_vectors(pomdp, prep)
    if init is not None:
        alphas = np.vstack([alphas, init.alphas])
        acts = np.concatenate([acts, init.actions])
    residual = np.inf
    stage = 0
    for stage in range(1, max_stages + 1):
        v_old = np.max(beliefs @ alphas.T, axis=1)
        gam = np.einsum("pst,kt->pks", prep.pair_matrix, alphas)
        new_a: list[FloatArray] = []
        new_u: list[IntArray] = []
        v_new = np.full(len(beliefs), -np.inf)
        todo = np.ones(len(beliefs), dtype=bool)
        while todo.any():
            idx = np.flatnonzero(todo)
            pick = rng.choice(idx, size=min(batch, idx.size), replace=False)
            a_b, u_b = _backup(beliefs[pick], gam, prep, alphas)
            worse = np.einsum("mn,mn->m", beliefs[pick], a_b) < v_old[pick]
            if worse.any():
                keep = np.argmax(beliefs[pick[worse]] @ alphas.T, axis=1)
                a_b[worse], u_b[worse] = alphas[keep], acts[keep]
            new_a.append(a_b)
            new_u.append(u_b)
            v_new = np.maximum(v_new, np.max(beliefs @ a_b.T, axis=1))
            todo = v_new < v_old - 1e-12
        alphas, acts = _unique(np.vstack(new_a), np.concatenate(new_u))
        # keep only vectors that are best somewhere on B (the others never change V on B)
        used = np.unique(np.argmax(beliefs @ alphas.T, axis=1))
        alphas, acts = alphas[used], acts[used]
        residual = float(np.max(np.abs(v_new - v_old)))
        if residual < tol:
            return AlphaPolicy(alphas, acts), stage, True, residual
    return AlphaPolicy(alphas, acts), stage, False, residual


def error_bound(pomdp: Pomdp, eps_b: float) -> float:
    """PBVI's bound (R_max - R_min) * eps_B / (1 - gamma)^2 on the live rewards."""
    if pomdp.gamma >= 1.0:
        return float("inf")
    r = pomdp.reward[:, pomdp.live]
    return float((r.max() - r.min()) * eps_b / (1.0 - pomdp.gamma) ** 2)


def solve(
    pomdp: Pomdp,
    starts: FloatArray,
    rng: np.random.Generator,
    *,
    n_points: int = 1000,
    depth: int = 20,
    explore: ExplorePolicy | None = None,
    init: AlphaPolicy | None = None,
    tol: float = 1e-4,
    max_stages: int = 300,
    probe_points: int = 200,
) -> SolveResult:
    """Sample reachable beliefs, run Perseus on them, and estimate the error bound.

    Args:
        pomdp: The POMDP.
        starts: [k, n] start beliefs over the live states.
        rng: Source of every draw.
        n_points: Size of the belief set.
        depth: Trajectory length when sampling beliefs.
        explore: Exploration policy for sampling (see `sample_beliefs`).
        init: Optional warm start (a lower bound).
        tol: Stage convergence threshold.
        max_stages: Upper limit on stages.
        probe_points: Fresh beliefs used to estimate the density eps_B (0 to skip).

    Returns:
        The policy with its convergence data and error bound.
    """
    pts = sample_beliefs(pomdp, starts, n_points, rng, depth=depth, explore=explore)
    policy, stages, converged, residual = perseus(
        pomdp, pts, rng, tol=tol, max_stages=max_stages, init=init)
    eps = float("nan")
    bound = float("nan")
    if probe_points > 0:
        probe = sample_beliefs(pomdp, starts, probe_points, rng, depth=depth, explore=explore)
        eps = density(pts, probe)
        bound = error_bound(pomdp, eps)
    return SolveResult(policy, stages, converged, residual, len(pts), eps, bound)


__all__ = ["AlphaPolicy", "ExplorePolicy", "Pomdp", "SolveResult", "density", "error_bound",
           "perseus", "sample_beliefs", "solve"]

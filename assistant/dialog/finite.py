"""Finite-horizon point-based value iteration (PBVI backups, vectorised) for turn-limited dialogs.

A dialog may ask at most `H` questions before it must serve, so its optimal policy depends on
the questions left. `pbvi_horizon` computes one alpha-vector set per number of decisions left:
``V_0`` holds only the episode-ending actions (``serve``), and ``V_t`` is the point-based backup
of ``V_{t-1}`` at every belief of the set `B` (Pineau, Gordon and Thrun, IJCAI 2003), using the
same factored, vectorised backup as `solver.perseus`.

Error bound (PBVI, finite horizon): with ``eps_B = max_{b' reachable} min_{b in B} ||b - b'||_1``,
``||V^B_t - V*_t||_inf <= (R_max - R_min) * eps_B * sum_{i<t} gamma^i`` (``= t (R_max - R_min)
eps_B`` for gamma = 1), since each backup adds at most ``(R_max - R_min) eps_B`` of error.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from assistant.dialog.solver import AlphaPolicy, Pomdp, _backup, _prepare, _unique
from bus.errors import BadInputError

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True, slots=True)
class HorizonPolicy:
    """Alpha-vector sets by decisions left: `stages[t]` is V_t (t = 0: ending actions only)."""

    stages: tuple[AlphaPolicy, ...]

    @property
    def horizon(self) -> int:
        """The largest number of decisions left that has its own value function."""
        return len(self.stages) - 1

    def _stage(self, to_go: int) -> AlphaPolicy:
        return self.stages[max(0, min(int(to_go), self.horizon))]

    def action(self, belief: FloatArray, to_go: int) -> int:
        """The best action at `belief` with `to_go` decisions left."""
        return self._stage(to_go).action(belief)

    def value(self, belief: FloatArray, to_go: int) -> float:
        """V_to_go(belief)."""
        return self._stage(to_go).value(belief)

    def actions_batch(self, beliefs: FloatArray, to_go: IntArray) -> IntArray:
        """Actions for many beliefs with their own decisions left ([m, n], [m] -> [m])."""
        out = np.zeros(len(beliefs), dtype=np.int64)
        t = np.clip(np.asarray(to_go), 0, self.horizon)
        for stage in np.unique(t):
            rows = np.flatnonzero(t == stage)
            out[rows] = self.stages[int(stage)].actions_batch(beliefs[rows])
        return out


def pbvi_horizon(pomdp: Pomdp, beliefs: FloatArray, horizon: int, *, batch: int = 256,
                 init: HorizonPolicy | None = None) -> HorizonPolicy:
    """Point-based backups of every belief of `beliefs`, `horizon` times.

    Args:
        pomdp: The POMDP; it must have actions that always end the episode (V_0).
        beliefs: [m, n] belief points over the live states.
        horizon: Decisions before only ending actions remain.
        batch: Beliefs backed up together (bounds memory).
        init: Unused placeholder for warm starts (finite-horizon backups start from V_0).

    Returns:
        The stage-indexed policy.
    """
    del init
    prep = _prepare(pomdp)
    if prep.ending.size == 0:
        raise BadInputError("finite-horizon PBVI needs actions that end the episode")
    alphas = prep.reward[prep.ending].copy()
    acts = prep.ending.copy()
    stages = [AlphaPolicy(*_unique(alphas, acts))]
    for _ in range(int(horizon)):
        cur = stages[-1]
        gam = np.einsum("pst,kt->pks", prep.pair_matrix, cur.alphas)
        new_a, new_u = [], []
        for lo in range(0, len(beliefs), batch):
            a_b, u_b = _backup(beliefs[lo:lo + batch], gam, prep, cur.alphas)
            new_a.append(a_b)
            new_u.append(u_b)
        alphas, acts = _unique(np.vstack(new_a), np.concatenate(new_u))
        used = np.unique(np.argmax(beliefs @ alphas.T, axis=1))
        stages.append(AlphaPolicy(alphas[used], acts[used]))
    return HorizonPolicy(tuple(stages))


def horizon_bound(pomdp: Pomdp, eps_b: float, horizon: int) -> float:
    """(R_max - R_min) * eps_B * sum_{i<horizon} gamma^i over the live rewards."""
    r = pomdp.reward[:, pomdp.live]
    steps = float(sum(pomdp.gamma**i for i in range(int(horizon))))
    return float((r.max() - r.min()) * eps_b * steps)

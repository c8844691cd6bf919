"""Belief points for point-based solvers: reachable beliefs by simulation, and set density."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    from assistant.dialog.solver import Pomdp

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
ExplorePolicy = Callable[[FloatArray, np.random.Generator], IntArray]


def sample_beliefs(
    pomdp: Pomdp,
    starts: FloatArray,
    n_points: int,
    rng: np.random.Generator,
    *,
    depth: int = 20,
    explore: ExplorePolicy | None = None,
    include_starts: bool = True,
) -> FloatArray:
    """Collect reachable beliefs by simulating trajectories from start beliefs.

    Args:
        pomdp: The POMDP.
        starts: [k, n] start beliefs over the live states.
        n_points: How many beliefs to return (starts included, duplicates removed).
        include_starts: False: only beliefs met along the trajectories, none equal to a start
            (fresh probes for the error-bound estimate).
        rng: Source of every draw.
        depth: Steps per trajectory.
        explore: Chooses actions from beliefs ([m, n] -> [m]); default uniform among the
            actions that can keep the episode going.

    Returns:
        [<= n_points, n] beliefs.
    """
    live = pomdp.live
    t_live = pomdp.transition[:, live][:, :, live]
    looping = np.flatnonzero(np.any(t_live > 0, axis=(1, 2)))
    if looping.size == 0:
        return np.unique(starts, axis=0)[:n_points]
    out = [starts]
    total = len(starts) if include_starts else 0
    n = live.size
    while total < n_points:
        m = min(256, max(16, n_points - total))
        b = starts[rng.integers(len(starts), size=m)]
        s = np.array([rng.choice(n, p=row) for row in b])
        alive = np.ones(m, dtype=bool)
        for _ in range(depth):
            a = explore(b, rng) if explore else looping[rng.integers(looping.size, size=m)]
            for act in np.unique(a):
                rows = np.flatnonzero((a == act) & alive)
                if rows.size == 0:
                    continue
                full = pomdp.transition[act][live[s[rows]]]            # [r, S]
                nxt = _sample_rows(full, rng)
                stays = ~pomdp.terminal[nxt]
                alive[rows[~stays]] = False
                rows, nxt = rows[stays], nxt[stays]
                if rows.size == 0:
                    continue
                o = _sample_rows(pomdp.observation[act][nxt], rng)
                s[rows] = np.searchsorted(live, nxt)
                nb = (b[rows] @ t_live[act]) * pomdp.observation[act][live][:, o].T
                nb /= nb.sum(axis=1, keepdims=True)
                b[rows] = nb
            out.append(b[alive].copy())
            total += int(alive.sum())
            if not alive.any():
                break
    return _keep_starts(np.vstack(out), len(starts), n_points, rng, include_starts)


def _keep_starts(found: FloatArray, n_starts: int, n_points: int, rng: np.random.Generator,
                 include_starts: bool = True) -> FloatArray:
    """`n_points` distinct beliefs of `found`: every start (its first rows), then random others.

    np.unique sorts its rows, so the starts are told apart by their first index before it, not
    as "the first len(starts) rows" of the sorted set: every start (the prior and each partial
    opening) must keep a point of its own, or the policy at that belief is an extrapolation.
    """
    rounded = np.round(found, 10)
    _, first = np.unique(rounded, axis=0, return_index=True)
    first = np.sort(first)
    starts, others = first[first < n_starts], first[first >= n_starts]
    if not include_starts:
        starts = starts[:0]
    room = max(0, n_points - len(starts))
    if len(others) > room:
        others = np.sort(rng.choice(others, size=room, replace=False))
    return np.asarray(rounded[np.concatenate([starts[:n_points], others])], dtype=np.float64)


def _sample_rows(prob: FloatArray, rng: np.random.Generator) -> IntArray:
    """One categorical draw per row of a probability matrix."""
    cum = np.cumsum(prob, axis=1)
    u = rng.random(len(prob))[:, None] * cum[:, -1:]
    return np.asarray(np.minimum(np.sum(cum <= u, axis=1), prob.shape[1] - 1), dtype=np.int64)


def density(points: FloatArray, probe: FloatArray) -> float:
    """Max over probe beliefs of the L1 distance to the nearest belief of `points`."""
    d = np.abs(probe[:, None, :] - points[None, :, :]).sum(axis=2)
    return float(np.max(np.min(d, axis=1)))

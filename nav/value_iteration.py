"""Batched value iteration of R-Max planning models: many agents on one grid, one numpy sweep.

The layout is chosen for speed: probabilities over the five neighbour slots of each cell (self,
up, down, left, right; `neighbour_slots`) as ``p[J, A, n, S]``, expected rewards ``r[A, n, S]``
and known masks ``known[A, n, S]``. The failure sink and s^v are folded in: a trapped move
carries its ``-rmax`` in ``r`` and leads to value 0; an unknown pair's Q is the optimism value
(the paper's T(s, a, s^v) = 1 with reward ``opt`` into a terminal s^v). The goal is terminal.
"""

from __future__ import annotations

import numpy as np

from nav.outcomes import N_ACTIONS, GridGeometry, Outcome

J_SLOTS = 5
"""Neighbour slots per cell: self, up, down, left, right."""


def neighbour_slots(geometry: GridGeometry) -> tuple[np.ndarray, np.ndarray]:
    """Neighbour states [S, J] and the slot of each (state, action, outcome) [S, A, O].

    A neighbour that is a wall is the cell itself; TRAPPED gets slot J (the failure sink).
    """
    g = geometry
    s = g.n_cells
    cols = [np.arange(s)] + [g.next_state[:, a, Outcome.INTENDED.code] for a in range(N_ACTIONS)]
    nbr = np.stack(cols, axis=1).astype(np.int64)
    slot = np.full(g.next_state.shape, J_SLOTS, dtype=np.int64)
    for j in range(J_SLOTS - 1, -1, -1):  # first matching slot wins (a bump is "self")
        slot = np.where(g.next_state == nbr[:, None, None, j], j, slot)
    return nbr, slot


def q_at(p: np.ndarray, r: np.ndarray, known: np.ndarray, v: np.ndarray, nbr: np.ndarray,
         rows: np.ndarray, states: np.ndarray, gamma: float, opt: float) -> np.ndarray:
    """Q [n, A] of each agent ``rows[i]`` in state ``states[i]`` (one backup, current values)."""
    vn = v[rows[:, None], nbr[states]]  # [n, J]
    pa = p[:J_SLOTS, :, rows, states]  # [J, A, n]
    q = r[:, rows, states] + gamma * np.einsum("jan,nj->an", pa, vn)
    q = np.where(known[:, rows, states], q, opt)
    return np.ascontiguousarray(q.T)


def sweep_values(p: np.ndarray, r: np.ndarray, known: np.ndarray, v: np.ndarray,
                 nbr: np.ndarray, goal: int, gamma: float, opt: float, max_sweeps: int,
                 tol: float, rows: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray, int]:
    """Synchronous value iteration of the R-Max models of agents `rows`, warm-started at `v`.

    Args:
        p: float32 [J+1, A, n, S] neighbour-slot probabilities (0 for unknown pairs).
        r: float32 [A, n, S] expected immediate rewards of known pairs.
        known: bool [A, n, S].
        v: float32 [n, S] values to start from.
        nbr: int [S, J] neighbour states.
        goal: the terminal goal state (value 0).
        gamma: discount.
        opt: value of an unknown pair.
        max_sweeps: cap on sweeps.
        tol: stop when no value changes by more than this in a sweep.
        rows: the agents to plan for (default: all).

    Returns:
        (values [len(rows), S], converged bool [len(rows)], number of sweeps done).
    """
    rows = np.arange(v.shape[0]) if rows is None else np.asarray(rows)
    v = v[rows]
    unknown = ~known[:, rows]
    # A state with an unknown action in every agent has the value `opt` in all of them (an
    # unknown pair's Q is the maximum), so only states fully known somewhere are swept.
    live = np.nonzero((~unknown).all(axis=0).any(axis=0))[0]
    stuck = np.ones(v.shape[1], dtype=bool)
    stuck[live] = False
    v[:, stuck] = opt
    v[:, goal] = 0.0
    live = live[live != goal]
    converged = np.ones(len(rows), dtype=bool)
    if len(live) == 0 or len(rows) == 0:
        return v, converged, 0
    sel = np.ix_(rows, live)
    p_l, r_l, u_l = p[:, :, sel[0], sel[1]], r[:, sel[0], sel[1]], unknown[:, :, live]
    nbr_t = np.ascontiguousarray(nbr[live].T)
    g = np.float32(gamma)
    sweeps = 0
    delta = np.zeros(len(rows), dtype=np.float32)
    for sweeps in range(1, max_sweeps + 1):  # noqa: B007 (the count is returned)
        vj = [g * v[:, nbr_t[j]] for j in range(J_SLOTS)]
        best = _q_action(p_l, r_l, u_l, vj, 0, opt)
        for a in range(1, N_ACTIONS):
            np.maximum(best, _q_action(p_l, r_l, u_l, vj, a, opt), out=best)
        delta = np.abs(best - v[:, live]).max(axis=1)
        v[:, live] = best
        if float(delta.max()) <= tol:
            break
    return v, delta <= tol, sweeps


def greedy_policy(p: np.ndarray, r: np.ndarray, known: np.ndarray, v: np.ndarray,
                  nbr: np.ndarray, gamma: float, opt: float) -> np.ndarray:
    """Greedy actions [n, S] with respect to values `v` (first maximum wins)."""
    g = np.float32(gamma)
    vj = [g * v[:, nbr[:, j]] for j in range(J_SLOTS)]
    unknown = ~known
    qs = [_q_action(p, r, unknown, vj, a, opt) for a in range(N_ACTIONS)]
    return np.asarray(np.stack(qs, axis=-1).argmax(axis=-1))


def _q_action(p: np.ndarray, r: np.ndarray, unknown: np.ndarray, vj: list[np.ndarray], a: int,
              opt: float) -> np.ndarray:
    q = np.multiply(p[0, a], vj[0])
    tmp = np.empty_like(q)
    for j in range(1, J_SLOTS):
        np.multiply(p[j, a], vj[j], out=tmp)
        q += tmp
    q += r[a]
    np.putmask(q, unknown[a], opt)
    return np.asarray(q)

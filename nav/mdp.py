"""Sparse grid MDPs of navigation tasks, vectorised value iteration and navigation success.

A `GridMDP` has one state per free cell plus the failure sink (`GridGeometry.fail`); its actions
are `nav.outcomes.ACTIONS`. Transitions are sparse: for each (state, action) the K = 5 outcome
slots of `nav.outcomes.OUTCOMES`, each with a next state (`next_idx[S, A, K]`) and a probability
(`prob[S, A, K]`). Rewards follow the KRR-RL paper's navigation task: every move costs
`step_cost`, entering the goal earns `+rmax` and ends the episode, being trapped costs `-rmax`
and ends it (the failure sink). `reward[S, A]` is the expected immediate reward. The goal and the
sink are terminal: their value is 0 and they are never left.

Value iteration solves the discounted problem V(s) = max_a R(s, a) + gamma * sum_k P_k V(s'_k),
with V = 0 on terminal states. An episode that is cut off after H steps is *truncated*, not
terminated: nothing here treats the cut-off as a terminal state; `success_probability` is where
the horizon enters (probability of entering the goal within H moves under a policy).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nav.outcomes import N_ACTIONS, N_OUTCOMES, Cell, GridGeometry

DEFAULT_STEP_COST = 1.0
DEFAULT_RMAX = 100.0


@dataclass(frozen=True, slots=True, eq=False)
class GridMDP:
    """A navigation task MDP over the free cells of a grid (plus the failure sink)."""

    geometry: GridGeometry
    next_idx: np.ndarray
    """int32 [S, A, K]: next state of each outcome slot (S = free cells + 1 sink)."""
    prob: np.ndarray
    """float64 [S, A, K]: probability of each outcome slot; rows sum to 1."""
    reward: np.ndarray
    """float64 [S, A]: expected immediate reward."""
    terminal: np.ndarray
    """bool [S]: the goal (if any) and the failure sink."""
    goal: int | None
    """State of the goal cell, or None for a goal-free model (only the sink is terminal)."""
    step_cost: float = DEFAULT_STEP_COST
    rmax: float = DEFAULT_RMAX

    @classmethod
    def from_outcomes(
        cls,
        geometry: GridGeometry,
        outcome_prob: np.ndarray,
        goal: Cell | None = None,
        step_cost: float = DEFAULT_STEP_COST,
        rmax: float = DEFAULT_RMAX,
    ) -> GridMDP:
        """Build the MDP from per-(cell, action) outcome probabilities.

        Args:
            geometry: the grid's state numbering and move targets.
            outcome_prob: [n_cells, A, O] or [n_cells, O] (the same for every action), the
                probability of each outcome in `nav.outcomes.OUTCOMES` order; rows sum to 1.
            goal: the goal cell (terminal, +rmax on entry), or None.
            step_cost: cost of every move.
            rmax: goal bonus and trap penalty.
        """
        p = np.asarray(outcome_prob, dtype=np.float64)
        n = geometry.n_cells
        if p.ndim == 2:
            p = np.broadcast_to(p[:, None, :], (n, N_ACTIONS, N_OUTCOMES))
        if p.shape != (n, N_ACTIONS, N_OUTCOMES):
            want = (n, N_ACTIONS, N_OUTCOMES)
            raise ValueError(f"outcome_prob must have shape {want}, not {p.shape}")
        if (p < -1e-12).any() or not np.allclose(p.sum(-1), 1.0, atol=1e-6):
            raise ValueError("outcome probabilities must be non-negative and sum to 1")
        prob = np.zeros((n + 1, N_ACTIONS, N_OUTCOMES))
        prob[:n] = p
        prob[n, :, 0] = 1.0  # the sink stays the sink
        nxt = np.empty((n + 1, N_ACTIONS, N_OUTCOMES), dtype=np.int32)
        nxt[:n] = geometry.next_state
        nxt[n] = n
        goal_state = None if goal is None else geometry.state(goal)
        return _finish(geometry, nxt, prob, goal_state, step_cost, rmax)

    @property
    def n_states(self) -> int:
        """Number of states including the failure sink."""
        return int(self.prob.shape[0])

    def with_goal(self, goal: Cell | None) -> GridMDP:
        """The same dynamics with another goal (rewards and terminal mask recomputed)."""
        goal_state = None if goal is None else self.geometry.state(goal)
        return _finish(self.geometry, self.next_idx, self.prob, goal_state,
                       self.step_cost, self.rmax)

    def with_rmax(self, rmax: float) -> GridMDP:
        """The same dynamics and goal with another arrival bonus and trap penalty."""
        return _finish(self.geometry, self.next_idx, self.prob, self.goal, self.step_cost,
                       rmax)

    def transition_matrix(self, policy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Next states and probabilities [S, K] when following `policy` ([S] action indices)."""
        s = np.arange(self.n_states)
        return self.next_idx[s, policy], self.prob[s, policy]


def _finish(geometry: GridGeometry, nxt: np.ndarray, prob: np.ndarray, goal: int | None,
            step_cost: float, rmax: float) -> GridMDP:
    n = geometry.n_cells
    terminal = np.zeros(n + 1, dtype=bool)
    terminal[n] = True
    bonus = np.where(nxt == n, -rmax, 0.0)
    if goal is not None:
        terminal[goal] = True
        bonus = bonus + np.where(nxt == goal, rmax, 0.0)
    reward = (prob * bonus).sum(-1) - step_cost
    reward[terminal] = 0.0
    for arr in (nxt, prob, reward, terminal):
        arr.setflags(write=False)
    return GridMDP(geometry=geometry, next_idx=nxt, prob=prob, reward=reward, terminal=terminal,
                   goal=goal, step_cost=float(step_cost), rmax=float(rmax))


def q_values(mdp: GridMDP, values: np.ndarray, gamma: float) -> np.ndarray:
    """One Bellman backup: Q[S, A] = R + gamma * sum_k P_k V(s'_k) (0 on terminal states)."""
    q = mdp.reward + gamma * (mdp.prob * values[mdp.next_idx]).sum(-1)
    q[mdp.terminal] = 0.0
    return np.asarray(q)


def value_iteration(
    mdp: GridMDP,
    gamma: float = 0.99,
    tol: float = 1e-6,
    max_iter: int = 100_000,
    v0: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Solve the MDP by synchronous value iteration.

    Stops when the largest change of V in one sweep is below ``tol * (1 - gamma) / gamma``
    (so V is within ``tol`` of the fixed point) or after `max_iter` sweeps.

    Returns:
        (V [S] float64, policy [S] int action indices; terminal states get action 0).
    """
    if not 0.0 <= gamma < 1.0:
        raise ValueError(f"gamma must be in [0, 1), not {gamma}")
    v = np.zeros(mdp.n_states) if v0 is None else np.array(v0, dtype=np.float64)
    v[mdp.terminal] = 0.0
    eps = tol * (1.0 - gamma) / max(gamma, 1e-12)
    q = q_values(mdp, v, gamma)
    for _ in range(max_iter):
        new = q.max(axis=1)
        delta = float(np.abs(new - v).max())
        v = new
        q = q_values(mdp, v, gamma)
        if delta <= eps:
            break
    policy = q.argmax(axis=1).astype(np.int64)
    policy[mdp.terminal] = 0
    return v, policy


@dataclass(frozen=True, slots=True)
class TaskObjective:
    """What a navigation policy is planned for: arrival bonus and trap penalty, and discount.

    The MDP's own `rmax` is the task's reward (what R-Max and the navigation experiments
    score); a caller that stakes more or less on arriving plans with another one.
    """

    rmax: float = DEFAULT_RMAX
    gamma: float = 0.99

    def policy(self, mdp: GridMDP, tol: float = 1e-3) -> np.ndarray:
        """The optimal policy of `mdp` under this objective (value iteration)."""
        task = mdp if mdp.rmax == self.rmax else mdp.with_rmax(self.rmax)
        return value_iteration(task, gamma=self.gamma, tol=tol)[1]


def success_probability(
    mdp: GridMDP, policy: np.ndarray, start: Cell, goal: Cell, horizon: int
) -> float:
    """Probability of entering `goal` within `horizon` moves from `start` under `policy`.

    The goal and the failure sink absorb; the goal need not be the MDP's own goal.
    """
    g = mdp.geometry
    s0, sg = g.state(start), g.state(goal)
    if s0 == sg:
        return 1.0
    nxt, p = mdp.transition_matrix(np.asarray(policy))
    p = p.copy()
    absorbing = mdp.terminal.copy()
    absorbing[sg] = True
    p[absorbing] = 0.0  # mass that reached an absorbing state leaves the walk
    dist = np.zeros(mdp.n_states)
    dist[s0] = 1.0
    reached = 0.0
    flat_nxt = nxt.ravel()
    for _ in range(int(horizon)):
        dist = np.bincount(flat_nxt, weights=(dist[:, None] * p).ravel(),
                           minlength=mdp.n_states).astype(np.float64)
        reached += float(dist[sg])
        dist[sg] = 0.0
        dist[g.fail] = 0.0
        if dist.sum() < 1e-12:
            break
    return min(1.0, reached)



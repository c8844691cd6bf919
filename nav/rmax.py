"""R-Max (Brafman and Tennenholtz 2002) for grid navigation, as the KRR-RL paper uses it.

The learner keeps counts per (state, action, outcome) (`nav.outcomes.OUTCOMES`). A pair is
*known* once it has `M` samples (`RMaxConfig.m_known`); its model is then the empirical outcome
distribution of those samples, and the next states come from the grid geometry. Unknown pairs
are planned as in the paper: T(s, a, s^v) = 1 into an absorbing, terminal state s^v with reward
`optimism`, which defaults to the *episodic* maximum value `rmax` (the largest return any
episode can have: reaching the goal), not the one-step Rmax repeated forever
(Rmax / (1 - gamma)). Rewards are the task's (known to the robot): `step_cost` per move, `+rmax`
on entering the goal, `-rmax` on being trapped. The policy is recomputed by value iteration
every `E` steps (`replan_every`) when the model changed since the last plan (warm-started value
iteration, `nav.value_iteration`). Between plans the agent acts greedily on the planned values
with one Bellman backup of the state it is in (as RTDP does), so a pair that became known since
the plan is not repeated blindly; an unknown action, whose value is the maximum, is always
preferred (the greedy choice of the R-Max model). Truncation (a cut-off episode) ends an
episode without any terminal transition: the last move is counted like any other.

Refresh rule (plain R-Max never revisits a known pair's estimate, so a changed world would stay
unlearned). Two rules, both in `Refresh`:

* drift: after a pair is known, its next `drift_window` samples are collected apart; when they
  are complete, if their outcome distribution differs from the learned one by a total-variation
  distance above `drift_threshold` *and* significantly (a G-test at `drift_alpha`), the learned
  counts are *replaced* by the fresh ones (and the agent replans); otherwise the fresh ones join
  the learned counts. This catches changes on the route the policy uses (e.g. a raised
  blocking rate) at a stated false-alarm rate.
* staleness: with `max_age` set, a known pair not tried for `max_age` agent steps becomes
  unknown again (counts cleared), so R-Max's optimism re-explores places the policy avoids
  (e.g. a blocking area whose rate went down). Off by default (the paper's plain R-Max).

Extraction (transfer of a partial world model) is starting from `prior_counts`: pairs with at
least `M` prior samples start known. Everything is vectorised over `n` independent agents
(trials) sharing one grid, so a batch of trials plans with one numpy value iteration.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from nav.mdp import GridMDP
from nav.outcomes import ACTIONS, N_ACTIONS, N_OUTCOMES, Cell, GridGeometry, Outcome
from nav.protocols import BatchNavEnvironment, NavEnvironment
from nav.value_iteration import J_SLOTS, greedy_policy, neighbour_slots, q_at, sweep_values


@dataclass(frozen=True, slots=True)
class Refresh:
    """How learned knowledge is refreshed when the world changes (see the module docstring)."""

    drift_threshold: float | None = 0.25
    """Total-variation distance above which fresh samples replace a known pair's model
    (None: plain R-Max, a known pair's model never changes). An effect-size floor below the
    changes that matter (a blocking area going from br 0.3 to 0.7 moves its outcomes by a TV of
    about 0.4); chance is ruled out by `drift_alpha`."""
    drift_window: int = 20
    """Fresh samples of a known pair compared with its model at a time. 20 because at the 1e-3
    false-alarm rate, 10 samples of a blocking area gone from br 0.3 to 0.7 give G of about 16
    against a critical 18.5, too weak to fire; 20 samples double G."""
    drift_alpha: float | None = 1e-3
    """False-alarm rate of the drift test: a window must also differ significantly from the
    model (a G-test of homogeneity between the window's and the model's counts, chi-square
    with one degree of freedom fewer than the outcomes seen). The total-variation threshold
    alone, on a small window against a model from as few as M samples, fires by chance in a
    stationary world. A window the test finds consistent joins the model's counts, so the
    estimate keeps sharpening while the world stays the same. None: the threshold alone, and
    windows that pass are dropped (the model stays the first M samples, as in plain R-Max)."""
    max_age: int | None = None
    """Agent steps after which an untried known pair becomes unknown again (None: never)."""


@dataclass(frozen=True, slots=True)
class RMaxConfig:
    """R-Max parameters (names after the paper: M, E, Rmax)."""

    m_known: int = 5
    """M: samples after which a (state, action) pair is known."""
    replan_every: int = 25
    """E: steps between policy recomputations (only when the model changed)."""
    rmax: float = 100.0
    """Goal bonus and trap penalty (the paper's Rmax)."""
    step_cost: float = 1.0
    """Cost of every move."""
    gamma: float = 0.99
    """Discount of the planner."""
    tol: float = 1e-2
    """Value-iteration stopping threshold (largest change of V in one sweep)."""
    max_sweeps: int = 2000
    """Cap on sweeps per plan (warm-started); a capped plan continues at the next schedule."""
    optimism: float | None = None
    """Value of an unknown pair; None means the episodic maximum, `rmax`."""
    refresh: Refresh = field(default_factory=Refresh)

    @property
    def v_opt(self) -> float:
        """The value planned for an unknown pair."""
        return float(self.rmax if self.optimism is None else self.optimism)


@dataclass(frozen=True, slots=True)
class EpisodeResult:
    """What one R-Max episode did."""

    success: bool
    """The goal was reached."""
    steps: int
    total_reward: float
    terminated: bool
    truncated: bool


class RMaxAgent:
    """R-Max over the free cells of a grid, for `n` independent agents (trials) at once."""

    def __init__(
        self,
        free: np.ndarray | GridGeometry,
        goal: Cell,
        config: RMaxConfig | None = None,
        *,
        n: int = 1,
        prior_counts: np.ndarray | None = None,
    ) -> None:
        """Create the agents.

        Args:
            free: the traversable mask ``[height, width]`` (map geometry, not dynamics), or its
                `GridGeometry`.
            goal: the task's goal cell.
            config: R-Max parameters.
            n: number of independent agents.
            prior_counts: int [S, A, O] or [n, S, A, O] counts to start from (extraction).
        """
        self.config = config or RMaxConfig()
        if self.config.m_known < 1 or self.config.replan_every < 1 or n < 1:
            raise ValueError("m_known, replan_every and n must be at least 1")
        g = free if isinstance(free, GridGeometry) else GridGeometry.from_free(free)
        self.geometry = g
        self.n = int(n)
        s = g.n_cells
        self._nbr, slot = neighbour_slots(g)
        self._onehot = np.eye(J_SLOTS + 1, dtype=np.float32)[slot]  # [S, A, O, J+1]
        self._counts = np.zeros((self.n, s, N_ACTIONS, N_OUTCOMES), dtype=np.int32)
        self._recent = np.zeros_like(self._counts)
        self._drifted = np.zeros((self.n, s, N_ACTIONS), dtype=bool)
        self._known = np.zeros((N_ACTIONS, self.n, s), dtype=bool)
        self._p = np.zeros((J_SLOTS + 1, N_ACTIONS, self.n, s), dtype=np.float32)
        self._r = np.zeros((N_ACTIONS, self.n, s), dtype=np.float32)
        self._last = np.zeros((self.n, s, N_ACTIONS), dtype=np.int64)
        self._v = np.full((self.n, s), self.config.v_opt, dtype=np.float32)
        self._rows = np.arange(self.n)
        self._dirty = np.ones(self.n, dtype=bool)
        self._converged = np.zeros(self.n, dtype=bool)
        self._clock = 0
        self.t = 0
        """Agent steps taken so far (the clock of the staleness rule)."""
        self.replans = 0
        """Number of (batched) plans computed so far."""
        self.sweeps = 0
        """Value-iteration sweeps done so far."""
        self.drift_refreshes = 0
        """Known pairs whose model the drift rule replaced so far (all agents together)."""
        self._goal = g.state(goal)
        if prior_counts is not None:
            self.load_counts(prior_counts)

    # -- knowledge -----------------------------------------------------------------------------

    @property
    def counts(self) -> np.ndarray:
        """Samples per (state, action, outcome) of the learned model, int32 [n, S, A, O]."""
        return self._counts.copy()

    @property
    def drifted(self) -> np.ndarray:
        """Pairs whose model the drift rule replaced, bool [n, S, A] (counts from after it)."""
        return self._drifted.copy()

    @property
    def known(self) -> np.ndarray:
        """Known pairs (at least M samples), bool [n, S, A]."""
        return np.ascontiguousarray(self._known.transpose(1, 2, 0))

    @property
    def goal(self) -> Cell:
        """The current goal cell."""
        return self.geometry.cell(self._goal)

    def load_counts(self, counts: np.ndarray) -> None:
        """Replace the learned counts (e.g. with a partial world model from another task)."""
        c = np.asarray(counts)
        shape = self._counts.shape
        if c.shape == shape[1:]:
            c = np.broadcast_to(c, shape)
        if c.shape != shape:
            raise ValueError(f"counts must be {shape[1:]} or {shape}, not {c.shape}")
        if (c < 0).any():
            raise ValueError("counts must be non-negative")
        self._counts[...] = c
        self._recent[...] = 0
        known = self._counts.sum(-1) >= self.config.m_known  # [n, S, A]
        self._known[...] = known.transpose(2, 0, 1)
        self._refresh(*np.nonzero(np.ones_like(known)))
        self._reset_values()

    def set_goal(self, goal: Cell) -> None:
        """Work on another goal with the same learned dynamics (forces a replan)."""
        self._goal = self.geometry.state(goal)
        self._refresh(*np.nonzero(self.known))
        self._reset_values()

    def outcome_probabilities(self, i: int = 0) -> np.ndarray:
        """Agent i's learned outcome distribution [S, A, O]; NaN rows for unknown pairs."""
        c = self._counts[i].astype(np.float64)
        tot = c.sum(-1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            p = c / tot
        p[~self._known[:, i].T] = np.nan
        return np.asarray(p)

    def rmax_mdp(self, i: int = 0) -> GridMDP:
        """Agent i's planning model as an explicit MDP with s^v (the paper's construction).

        States: the free cells, the failure sink, then s^v (terminal). Known pairs follow their
        learned outcome distribution; unknown pairs go to s^v with reward `optimism`.
        """
        g = self.geometry
        s = g.n_cells
        known = self._known[:, i].T
        p = np.where(known[..., None], np.nan_to_num(self.outcome_probabilities(i)), 0.0)
        p[~known, Outcome.STAY.code] = 1.0  # placeholder rows, replaced by s^v below
        base = GridMDP.from_outcomes(g, p, goal=self.goal, step_cost=self.config.step_cost,
                                     rmax=self.config.rmax)
        sv = s + 1
        nxt = np.concatenate([base.next_idx, np.full((1, N_ACTIONS, N_OUTCOMES), sv)], axis=0)
        prob = np.concatenate([base.prob, np.zeros((1, N_ACTIONS, N_OUTCOMES))], axis=0)
        prob[sv, :, 0] = 1.0
        reward = np.concatenate([base.reward, np.zeros((1, N_ACTIONS))], axis=0)
        unknown = np.zeros((s + 2, N_ACTIONS), dtype=bool)
        unknown[:s] = ~known
        unknown[self._goal] = False
        nxt[unknown] = sv
        prob[unknown] = 0.0
        prob[unknown, 0] = 1.0
        reward[unknown] = self.config.v_opt
        terminal = np.concatenate([base.terminal, [True]])
        return GridMDP(geometry=g, next_idx=nxt.astype(np.int32), prob=prob, reward=reward,
                       terminal=terminal, goal=self._goal, step_cost=self.config.step_cost,
                       rmax=self.config.rmax)

    # -- acting and learning --------------------------------------------------------------------

    def plan(self, rows: np.ndarray | None = None) -> None:
        """Recompute agents' values now (value iteration of their R-Max models; default all)."""
        cfg = self.config
        rows = self._rows if rows is None else np.asarray(rows)
        v, conv, sweeps = sweep_values(self._p, self._r, self._known, self._v, self._nbr,
                                       self._goal, cfg.gamma, cfg.v_opt, cfg.max_sweeps,
                                       cfg.tol, rows)
        self._v[rows] = v
        self._dirty[rows] = False
        self._converged[rows] = conv
        self._clock = 0
        self.replans += 1
        self.sweeps += sweeps

    def act(self, states: np.ndarray) -> np.ndarray:
        """Actions (int [n]) of the agents in `states` (int [n] state indices).

        Every `E` steps, replans the agents whose model changed (or whose last plan hit the
        sweep cap); then backs up the value of each agent's state and takes the greedy action
        (first maximum).
        """
        if self._clock >= self.config.replan_every:
            if self.config.refresh.max_age is not None:
                self._forget_stale()
            due = np.nonzero(self._dirty | ~self._converged)[0]
            if len(due):
                self.plan(due)
            self._clock = 0
        st = np.asarray(states, dtype=np.int64)
        q = q_at(self._p, self._r, self._known, self._v, self._nbr, self._rows, st,
                 self.config.gamma, self.config.v_opt)
        best = q.max(axis=1)
        not_goal = st != self._goal
        self._v[self._rows[not_goal], st[not_goal]] = best[not_goal]
        return np.asarray(q.argmax(axis=1))

    def observe(self, states: np.ndarray, actions: np.ndarray, outcomes: np.ndarray,
                active: np.ndarray | None = None) -> None:
        """Record one move per agent (outcome codes int [n]; agents not `active` are skipped)."""
        st, ac, oc = (np.asarray(a, dtype=np.int64) for a in (states, actions, outcomes))
        mask = np.ones(self.n, dtype=bool) if active is None else np.array(active, dtype=bool)
        mask &= oc >= 0
        self.t += 1
        self._clock += 1
        idx = np.nonzero(mask)[0]
        if len(idx) == 0:
            return
        s, a, o = st[idx], ac[idx], oc[idx]
        self._last[idx, s, a] = self.t
        was_known = self._known[a, idx, s]
        new = ~was_known
        if new.any():
            n_, s_, a_ = idx[new], s[new], a[new]
            self._counts[n_, s_, a_, o[new]] += 1
            done = self._counts[n_, s_, a_].sum(-1) >= self.config.m_known
            if done.any():
                self._known[a_[done], n_[done], s_[done]] = True
                self._refresh(n_[done], s_[done], a_[done])
                self._dirty[n_[done]] = True
        if was_known.any() and self.config.refresh.drift_threshold is not None:
            self._drift(idx[was_known], s[was_known], a[was_known], o[was_known])

    def step_batch(self, env: BatchNavEnvironment, cells: np.ndarray, active: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Act and learn one batched move; returns (cells, reward, terminated, truncated)."""
        states = np.where(active, self.geometry.states(cells), self._goal)
        actions = self.act(states)
        res = env.step_batch(actions)
        self.observe(states, actions, res.outcome, active)
        return res.cells, res.reward, res.terminated, res.truncated

    def run_batch_episode(self, env: BatchNavEnvironment, start: Cell,
                          max_steps: int = 100_000) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Run one episode in every agent until all ended (the env truncates).

        Returns:
            (success bool [n], steps int [n], total reward float [n]).
        """
        cells = env.reset_batch(start, self.goal, self.n)
        active = np.ones(self.n, dtype=bool)
        success = np.zeros(self.n, dtype=bool)
        steps = np.zeros(self.n, dtype=np.int64)
        total = np.zeros(self.n)
        goal = np.array(self.goal)
        for _ in range(max_steps):
            if not active.any():
                break
            cells, reward, term, trunc = self.step_batch(env, cells, active)
            total += np.where(active, reward, 0.0)
            steps += active
            success |= active & term & (cells == goal).all(axis=1)
            active &= ~(term | trunc)
        return success, steps, total

    def run_episode(self, env: NavEnvironment, start: Cell, max_steps: int = 100_000,
                    should_stop: Callable[[], bool] | None = None) -> EpisodeResult:
        """Run one episode of agent 0 against a one-at-a-time environment.

        `should_stop` is polled before every move (e.g. ``event.is_set``); stopping is a
        truncation. `max_steps` is a safety cap; the environment's own limit truncates first.
        """
        if self.n != 1:
            raise ValueError("run_episode drives a single agent (n=1)")
        cell = env.reset(start, self.goal)
        total, steps = 0.0, 0
        for _ in range(max_steps):
            if should_stop is not None and should_stop():
                return EpisodeResult(False, steps, total, False, True)
            s = self.geometry.state(cell)
            a = int(self.act(np.array([s]))[0])
            res = env.step(ACTIONS[a])
            cell = (int(res.cell[0]), int(res.cell[1]))
            if res.outcome is not None:
                outcome = Outcome(res.outcome)
            elif res.terminated and cell != self.goal:
                outcome = Outcome.TRAPPED
            else:
                outcome = self.geometry.classify(s, a, self.geometry.state(cell))
            self.observe(np.array([s]), np.array([a]), np.array([outcome.code]))
            total += float(res.reward)
            steps += 1
            if res.terminated or res.truncated:
                return EpisodeResult(bool(res.terminated) and cell == self.goal, steps, total,
                                     bool(res.terminated), bool(res.truncated))
        return EpisodeResult(False, steps, total, False, True)

    def policy(self, i: int = 0) -> np.ndarray:
        """Agent i's greedy policy on its current values (action indices, [S])."""
        pol = greedy_policy(self._p[:, :, i : i + 1], self._r[:, i : i + 1],
                            self._known[:, i : i + 1], self._v[i : i + 1], self._nbr,
                            self.config.gamma, self.config.v_opt)
        return np.asarray(pol[0], dtype=np.int64)

    def values(self, i: int = 0) -> np.ndarray:
        """Agent i's current values, [S]."""
        return np.asarray(self._v[i], dtype=np.float64)

    # -- internals -----------------------------------------------------------------------------

    def _reset_values(self) -> None:
        self._v[...] = self.config.v_opt
        self._dirty[...] = True
        self._clock = self.config.replan_every

    def _refresh(self, n: np.ndarray, s: np.ndarray, a: np.ndarray) -> None:
        """Recompute slot probabilities and rewards of pairs (n, s, a) from their counts."""
        cfg = self.config
        c = self._counts[n, s, a].astype(np.float32)
        tot = np.maximum(c.sum(-1, keepdims=True), 1.0)
        p = np.einsum("po,poj->pj", c / tot, self._onehot[s, a])  # [P, J+1]
        p[~self._known[a, n, s]] = 0.0
        self._p[:, a, n, s] = p.T
        to_goal = (p[:, :J_SLOTS] * (self._nbr[s] == self._goal)).sum(-1)
        self._r[a, n, s] = -cfg.step_cost + cfg.rmax * to_goal - cfg.rmax * p[:, J_SLOTS]

    def _drift(self, n: np.ndarray, s: np.ndarray, a: np.ndarray, o: np.ndarray) -> None:
        self._recent[n, s, a, o] += 1
        full = self._recent[n, s, a].sum(-1) >= self.config.refresh.drift_window
        if not full.any():
            return
        n, s, a = n[full], s[full], a[full]
        fresh = self._recent[n, s, a].astype(np.float64)
        learned = self._counts[n, s, a].astype(np.float64)
        tv = 0.5 * np.abs(fresh / fresh.sum(-1, keepdims=True)
                          - learned / learned.sum(-1, keepdims=True)).sum(-1)
        changed = tv > float(self.config.refresh.drift_threshold or 0.0)
        alpha = self.config.refresh.drift_alpha
        if alpha is not None:
            changed &= homogeneity_g(fresh, learned) > chi2_critical(fresh + learned, alpha)
        if changed.any():
            cn, cs, ca = n[changed], s[changed], a[changed]
            self.drift_refreshes += int(changed.sum())
            self._drifted[cn, cs, ca] = True
            self._counts[cn, cs, ca] = self._recent[cn, cs, ca]
            self._refresh(cn, cs, ca)
            self._dirty[cn] = True
        if alpha is not None and (~changed).any():
            # a window the test finds consistent with the model is the same world: its samples
            # join the model, which sharpens the estimate and the power of the next tests
            kn, ks, ka = n[~changed], s[~changed], a[~changed]
            self._counts[kn, ks, ka] += self._recent[kn, ks, ka]
            self._refresh(kn, ks, ka)
            self._dirty[kn] = True
        self._recent[n, s, a] = 0

    def _forget_stale(self) -> None:
        age = self.config.refresh.max_age
        if age is None:
            return
        stale = self._known.transpose(1, 2, 0) & (self.t - self._last > age)  # [n, S, A]
        if not stale.any():
            return
        n, s, a = np.nonzero(stale)
        self._known[a, n, s] = False
        self._counts[n, s, a] = 0
        self._recent[n, s, a] = 0
        self._p[:, a, n, s] = 0.0
        self._r[a, n, s] = 0.0
        self._dirty[n] = True


def homogeneity_g(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """G statistic of the hypothesis that count rows `a` and `b` share one distribution, [P]."""
    na, nb = a.sum(-1, keepdims=True), b.sum(-1, keepdims=True)
    pooled = (a + b) / np.maximum(na + nb, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        ga = np.where(a > 0, a * np.log(a / (na * pooled)), 0.0)
        gb = np.where(b > 0, b * np.log(b / (nb * pooled)), 0.0)
    return np.asarray(2.0 * (ga.sum(-1) + gb.sum(-1)))


def chi2_critical(pooled: np.ndarray, alpha: float) -> np.ndarray:
    """The (1 - alpha) chi-square quantile for each row's degrees of freedom, [P]."""
    from scipy.stats import chi2

    df = np.maximum((pooled > 0).sum(-1) - 1, 1)
    return np.asarray(chi2.ppf(1.0 - alpha, df))

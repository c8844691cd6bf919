"""Procedure 1: idle-time learning of navigation dynamics with R-Max, written back to the KB.

While the robot has no task, a task selector Δ picks a navigation task (start, goal, and the
exogenous factor values it practises under); the guidance functions say what the task's state
is (`f_v`: the robot's cell is endogenous, the factors are exogenous) and which actions matter
(`f_a`: the four grid moves). R-Max (`nav.rmax.RMaxAgent`, one agent per condition of the
exogenous factors, because the dynamics differ between conditions) works on the task against a
`nav.protocols.NavEnvironment` until the task converges (its last `patience` episodes
changed nothing: no pair became known and the drift rule refreshed none) or learning is
interrupted (a `threading.Event`, a step or episode
budget). Then, also when interrupted, the so-far-known counts are aggregated by the dependency
structure of the knowledge base: per (area, values of the factors affecting the area, move),
summed over cells (and over conditions for areas no factor affects), and written to the knowledge
base as pr-atoms plus counts (`KnowledgeBase.update`).

Learning resumes: each agent starts from the per-cell counts stored with the knowledge, and
(Procedure 1, lines 5-6) from Procedure 2's partial world model wherever the knowledge base
knows a pair's context and the stored counts do not (`reasoning.extraction`), so R-Max explores
only what the knowledge base does not know.

A changed world (the drift rule of `nav.rmax` replaced a known pair's model, and the area's
other counts confirm the change: `confirmed_changes`) makes the counts of its whole area
stale: for every such (area, factor values), the (cell, move) pairs that have not been
re-learned since are written back with zero counts (forgotten), so the area's rates come from
after the change only (moves with no fresh data take the area's pooled rate, the store's
back-off), and R-Max re-explores those cells. Forgetting is what lets a changed world show
in the rates: otherwise the many old samples of the cells the robot has not re-tried keep the
area's rate near its old value long after the change (docs/calibration.md).
"""

from __future__ import annotations

import itertools
import threading
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import partial

import numpy as np

from nav.outcomes import ACTIONS, N_OUTCOMES
from nav.protocols import NavEnvironment
from nav.rmax import RMaxAgent, RMaxConfig, chi2_critical, homogeneity_g
from reasoning.construction import default_horizon, geometry
from reasoning.extraction import observed_counts, partial_model
from reasoning.protocols import KnowledgeSource
from reasoning.store import entries_from_counts
from reasoning.types import CellCounts, Context, FactorKey, LearnedKnowledge

# The value types of a session, defined with the protocols' other types and re-exported here.
from reasoning.types import EpisodeLog as EpisodeLog
from reasoning.types import LearnReport as LearnReport
from reasoning.types import Task as Task
from sim_world.grid_sim import GridSimulator
from sim_world.map_model import SHOP
from sim_world.office_map import OfficeMap

EnvFactory = Callable[[Mapping[str, str], np.random.Generator, int], NavEnvironment]
CellKey = tuple[FactorKey, tuple[int, int], str]
"""(factor condition, cell, move): one row of the per-cell counts."""


@dataclass(frozen=True, slots=True)
class VariableSplit:
    """f^V's answer: which variables the task's MDP models, which only affect outcomes."""

    endogenous: tuple[str, ...]
    exogenous: tuple[str, ...]


def f_v(office: OfficeMap, task: Task) -> VariableSplit:
    """Guidance f^V: the robot's cell is endogenous; every map factor is exogenous."""
    return VariableSplit(("cell",), tuple(f.name for f in office.factors))


def f_a(task: Task) -> tuple[str, ...]:
    """Guidance f^A: the actions that change the robot's cell (the four grid moves)."""
    return tuple(m.value for m in ACTIONS)


def conditions_of(office: OfficeMap) -> list[FactorKey]:
    """Every combination of factor values (the conditions to practise under)."""
    names = [f.name for f in office.factors]
    combos = itertools.product(*(f.values for f in office.factors))
    return [tuple(sorted(zip(names, c, strict=True))) for c in combos] or [()]


def default_tasks(office: OfficeMap, conditions: Sequence[FactorKey]) -> list[Task]:
    """Shop to every room and back, under every condition."""
    tasks = []
    for condition in conditions:
        for room in office.rooms:
            tasks += [Task(SHOP, room, condition), Task(room, SHOP, condition)]
    return tasks


@dataclass(frozen=True, slots=True)
class LearnConfig:
    """Budgets and parameters of one idle-learning session."""

    episodes: int = 60
    """Episode budget of the session."""
    steps: int | None = None
    """Step budget of the session (None: only the episode budget)."""
    horizon: int | None = None
    """Step limit per episode (None: 200 on 30x30, 300 on 50x50)."""
    patience: int = 10
    """A task has converged when none of its last `patience` episodes changed the model (made
    a pair known or had the drift rule refresh one). A pair's drift test needs `drift_window`
    (20) fresh samples, several episodes' worth, so the patience must outlast them: with a
    shorter one, a task declares convergence after a change of the world before the drift test
    could fire, and the estimate stays near its old value."""
    rmax: RMaxConfig = field(default_factory=RMaxConfig)
    area_drift_alpha: float = 1e-6
    """False-alarm rate of the area test that must confirm a drift before an area's stale
    counts are forgotten: the drifted pairs' fresh counts, pooled, against the area's other
    counts, pooled (a G-test of homogeneity). One pair's drift test runs at 1e-3 on every
    20-sample window, about a thousand windows a session, so a session expects about one false
    alarm; unconfirmed, one such window (say 20 stays in a row in ba4 at br 0.7, where a stay
    has probability .72) would forget the whole area's counts and learn it as a wall, in every
    condition. A real change (br 0.1 to 0.7) gives G of about 40 on a single window; the
    critical value here is 24-28 (1-2 degrees of freedom), so real changes pass and lone
    unlucky windows do not."""
    conditions: tuple[FactorKey, ...] | None = None
    """Factor conditions to practise under (None: every combination of the map's factors)."""
    extraction: bool = True
    """Start each agent from the knowledge base's partial world model (Procedure 2) where it
    knows a pair's context, so R-Max explores only what the knowledge base does not know
    (`reasoning.extraction`); False: from the stored per-cell counts alone."""


class IdleLearner:
    """Procedure 1 over a knowledge base (see the module docstring)."""

    def __init__(self, kb: KnowledgeSource, rng: np.random.Generator,
                 config: LearnConfig | None = None, env_factory: EnvFactory | None = None,
                 tasks: Sequence[Task] | None = None) -> None:
        self.kb = kb
        self.office = kb.office
        self.rng = rng
        self.config = config or LearnConfig()
        self.horizon = self.config.horizon or default_horizon(self.office)
        self.conditions = list(self.config.conditions or conditions_of(self.office))
        self.tasks = list(tasks) if tasks is not None else default_tasks(self.office,
                                                                         self.conditions)
        if not self.tasks:
            raise ValueError("no tasks to practise")
        self._env_factory = env_factory or self._grid_env
        self._agents: dict[FactorKey, RMaxAgent] = {}
        self._envs: dict[FactorKey, NavEnvironment] = {}
        self._episodes_of: dict[Task, int] = dict.fromkeys(self.tasks, 0)
        self._quiet: dict[Task, int] = dict.fromkeys(self.tasks, 0)
        self._extracted: dict[FactorKey, np.ndarray] = {}
        self.forgotten: tuple[Context, ...] = ()
        """The contexts the last write-back forgot (the world changed there: module docstring)."""

    def _grid_env(self, condition: Mapping[str, str], rng: np.random.Generator, horizon: int
                  ) -> NavEnvironment:
        return GridSimulator(self.office, condition, rng, max_steps=horizon,
                             step_cost=self.config.rmax.step_cost, rmax=self.config.rmax.rmax)

    # -- the task selector and the agents ------------------------------------------------

    def select(self) -> Task | None:
        """Δ: the least-practised task that has not converged (None when all have).

        Ties go to tasks under a condition the human knowledge calls busy (busy(A, V): some area
        is busy when a factor has value V), so what changes most is learned first.
        """
        open_tasks = [t for t in self.tasks if self._quiet[t] < self.config.patience]
        if not open_tasks:
            return None
        busy_values = {v for _, v in self.kb.busy()}

        def rank(t: Task) -> tuple[int, bool, int]:
            busy = any(v in busy_values for _, v in t.condition)
            return (self._episodes_of[t], not busy, self.tasks.index(t))

        return min(open_tasks, key=rank)

    def agent(self, condition: FactorKey, goal: tuple[int, int]) -> RMaxAgent:
        """The R-Max agent of a condition, aimed at `goal`, created from the knowledge base.

        It starts (Procedure 1, lines 5-6) from the stored per-cell counts of the condition
        (learning resumes) and, for every pair with fewer than M of them whose context the
        knowledge base knows, from Procedure 2's partial world model (`reasoning.extraction`):
        so it explores only what the knowledge base does not know. The model's counts are
        subtracted again at the write-back (`aggregate`), so they are never counted twice.
        """
        agent = self._agents.get(condition)
        if agent is None:
            g = geometry(self.office)
            stored = np.zeros((g.n_cells, len(ACTIONS), N_OUTCOMES), dtype=np.int32)
            moves = [m.value for m in ACTIONS]
            for c in self.kb.learned().cells:
                if c.factors == condition and self.office.is_free(c.cell):
                    stored[g.state(c.cell), moves.index(c.move)] = c.counts
            m = self.config.rmax.m_known
            extracted = np.zeros_like(stored)
            if self.config.extraction and self.kb.learned().known():
                model = partial_model(self.kb, condition, m)
                fill = model.known & (stored.sum(axis=-1) < m)
                extracted = np.where(fill[..., None], model.prior_counts(), 0).astype(np.int32)
            self._extracted[condition] = extracted
            agent = RMaxAgent(g, goal, self.config.rmax, prior_counts=stored + extracted)
            self._agents[condition] = agent
            self._envs[condition] = self._env_factory(dict(condition), self.rng, self.horizon)
        elif agent.goal != goal:
            agent.set_goal(goal)
        return agent

    # -- the loop --------------------------------------------------------------------------

    def _stopped(self, stop: threading.Event | None, steps: int) -> bool:
        return (stop is not None and stop.is_set()) or (
            self.config.steps is not None and steps >= self.config.steps)

    def run(self, stop: threading.Event | None = None,
            on_episode: Callable[[EpisodeLog], None] | None = None) -> LearnReport:
        """Practise until every task converged, a budget is spent or `stop` is set; write back.

        The write-back happens in every case (also when interrupted mid-episode, which
        truncates that episode), so what was learned so far is never lost.
        """
        logs: list[EpisodeLog] = []
        steps = 0
        ended = "episodes"
        while len(logs) < self.config.episodes:
            if self._stopped(stop, steps):
                ended = "interrupted" if stop is not None and stop.is_set() else "steps"
                break
            task = self.select()
            if task is None:
                ended = "converged"
                break
            agent = self.agent(task.condition, self.office.region(task.goal).anchor)
            known_before = int(agent.known.sum())
            drift_before = agent.drift_refreshes
            result = agent.run_episode(
                self._envs[task.condition], self.office.region(task.start).anchor,
                max_steps=self.horizon + 1,
                should_stop=partial(self._should_stop, stop, steps, agent, agent.t))
            steps += result.steps
            newly = int(agent.known.sum()) - known_before
            refreshed = agent.drift_refreshes - drift_before
            self._episodes_of[task] += 1
            self._quiet[task] = 0 if newly + refreshed > 0 else self._quiet[task] + 1
            log = EpisodeLog(task, result.success, result.steps, newly, refreshed)
            logs.append(log)
            if on_episode is not None:
                on_episode(log)
        else:
            if self.select() is None:
                ended = "converged"
        if ended == "episodes" and self._stopped(stop, steps):
            ended = "interrupted" if stop is not None and stop.is_set() else "steps"
        learned = self.aggregate({"episodes": len(logs), "steps": steps, "ended": ended})
        version = self.kb.update(learned)
        return LearnReport(tuple(logs), steps, ended, version, self.kb.learned())

    def _should_stop(self, stop: threading.Event | None, base: int, agent: RMaxAgent,
                     t0: int) -> bool:
        return self._stopped(stop, base + agent.t - t0)

    def aggregate(self, meta: Mapping[str, object] | None = None) -> LearnedKnowledge:
        """All counts known now, per context (dependency structure) and per cell.

        The per-cell counts are the stored ones with this session's agents' counts in place of
        the conditions they practised (each agent started from the stored counts of its
        condition), so the context totals are complete and `KnowledgeBase.update` can let them
        replace the stored ones.
        """
        moves = [m.value for m in ACTIONS]
        table: dict[CellKey, tuple[int, ...]] = {
            (c.factors, c.cell, c.move): c.counts for c in self.kb.learned().cells
            if c.factors not in self._agents
        }
        g = geometry(self.office)
        drifted: set[CellKey] = set()
        for condition, agent in self._agents.items():
            counts = observed_counts(agent.counts[0], self._extracted[condition],
                                     agent.drifted[0])  # [S, A, O], without the extracted
            for s, a in zip(*np.nonzero(counts.sum(axis=-1)), strict=True):
                table[(condition, g.cell(int(s)), moves[int(a)])] = tuple(
                    int(c) for c in counts[s, a])
            for s, a in zip(*np.nonzero(agent.drifted[0]), strict=True):
                drifted.add((condition, g.cell(int(s)), moves[int(a)]))
        affecting = {a: sorted(f.name for f in self.office.factors if a in f.affects)
                     for a in self.office.area_names}

        def context(condition: FactorKey, cell: tuple[int, int], move: str) -> Context:
            area = self.office.area_of(cell)
            values = dict(condition)
            return Context(area, tuple((f, values[f]) for f in affecting[area] if f in values),
                           move)

        ctx = {k: context(*k) for k in table if self.office.is_free(k[1])}
        # Forget the stale cells of every area the world changed in (module docstring).
        changed = confirmed_changes(table, ctx, drifted, self.config.area_drift_alpha)
        stale = {k for k, c in ctx.items() if (c.area, c.factors) in changed}
        zero = (0,) * N_OUTCOMES
        for k in stale - drifted:
            table[k] = zero
        rows = [(ctx[k], counts) for k, counts in table.items() if k in ctx and counts != zero]
        cells = tuple(CellCounts(f, c, m, v) for (f, c, m), v in sorted(table.items()))
        forgotten = tuple(sorted({ctx[k] for k in stale}))
        self.forgotten = forgotten
        return LearnedKnowledge(self.office.name, entries_from_counts(rows), cells,
                                self.config.rmax.m_known, meta=dict(meta or {}),
                                forgotten=forgotten)


def confirmed_changes(table: Mapping[CellKey, tuple[int, ...]], ctx: Mapping[CellKey, Context],
                      drifted: set[CellKey], alpha: float) -> set[tuple[str, FactorKey]]:
    """The (area, factor values) whose drift the area's own counts confirm.

    A candidate is an (area, factor values) with a drifted (cell, move) pair. It is confirmed
    when the drifted pairs' counts (fresh, from after the drift), pooled over the area's cells
    and moves, differ from the area's other counts, pooled, by a G-test of homogeneity at false-
    alarm rate `alpha` (or when there are no other counts, so there is nothing to forget). See
    `LearnConfig.area_drift_alpha` for why one pair's drift is not enough.
    """
    fresh: dict[tuple[str, FactorKey], np.ndarray] = {}
    for k in drifted:
        if k in ctx:
            group = (ctx[k].area, ctx[k].factors)
            fresh[group] = fresh.get(group, np.zeros(N_OUTCOMES)) + np.asarray(table[k])
    old = {group: np.zeros(N_OUTCOMES) for group in fresh}
    for k, c in ctx.items():
        group = (c.area, c.factors)
        if group in old and k not in drifted:
            old[group] += np.asarray(table[k])
    confirmed = set()
    for group, f in fresh.items():
        o = old[group]
        if o.sum() == 0 or float(homogeneity_g(f[None], o[None])[0]) > float(
                chi2_critical((f + o)[None], alpha)[0]):
            confirmed.add(group)
    return confirmed

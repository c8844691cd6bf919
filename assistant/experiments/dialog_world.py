"""The delivery experiments' world: what the robot knows about navigation, and the simulator.

A `NavKnowledge` is the robot's navigation model under one world model: the success rate P^N of
every shop<->room task (which gives T^D for the dialog) and the navigation policy per goal. It
comes either from the real pipeline (R-Max learning in the grid simulator, written into the
P-log knowledge base, read back through Procedure 2: `from_kb`) or, where that pipeline is not
available, from the simulator's outcome table at a given blocking rate (`from_simulator`: the
model R-Max converges to, planned with value iteration). `GridNavigator` executes the robot's
policies in the true grid simulator, many episodes at once.
"""

from __future__ import annotations

import functools
import os
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from assistant.delivery import SHOP, NavBatch, NavOutcome
from assistant.dialog.from_kb import delivery_success_matrix
from nav.mdp import GridMDP, success_probability
from nav.outcomes import GridGeometry
from reasoning.construction import DELIVERY_LEG
from sim_world.grid_sim import GridSimulator, outcome_table
from sim_world.office_map import OfficeMap

FloatArray = npt.NDArray[np.float64]

HORIZON = 200
"""Steps a navigation task may take (the paper's small-domain limit)."""

WRONG_SERVE_PENALTY = 40.0
"""Extra cost of serving a wrong request, in the dialog POMDP of `run`, `chat` and the
experiments (half the paper's failure penalty; not part of the reported overall reward).

The paper's reward alone (80 T^D - 80 (1 - T^D)) with its assumption that the second dialog is
correct makes a wrong serve cost only the risk and moves of the extra legs: a serve to an easy
room is then a cheap bet even on a flat belief (before this penalty, `bench table2` found the
policy serving room4 on 68 % of random beliefs at br 0.1, mean entropy 3.0 bits, and the
run-time policy served room4 for a room5 request with no question). A person handed the wrong
item waits for a second trip and a second dialog; this charges for that."""


@dataclass(frozen=True, slots=True)
class NavKnowledge:
    """The robot's navigation model: P^N per (start, goal) and a policy per goal region."""

    source: str
    """Where it came from (printed in the experiments' notes)."""
    geometry: GridGeometry
    success: Mapping[tuple[str, str], float]
    policies: Mapping[str, npt.NDArray[np.int64]]
    """Goal region -> action per state of `geometry`."""
    steps: Mapping[tuple[str, str], float]
    """Expected moves of each task (until arrival, trap or the horizon)."""
    rmax: float = 100.0
    step_cost: float = 1.0
    td: FloatArray | None = None
    """T^D as the knowledge base computed it (Procedure 2), when it came from one."""

    def p(self, start: str, goal: str) -> float:
        """P^N(start, goal)."""
        return float(self.success[(start, goal)])

    def delivery_success(self, requests: Sequence[Any]) -> FloatArray:
        """T^D over `requests`: the knowledge base's, else built from this model's P^N."""
        if self.td is not None and self.td.shape == (len(requests), len(requests)):
            return self.td
        return delivery_success_matrix(requests, self.p, SHOP)

    def serve_navigation_reward(self, requests: Sequence[Any]) -> FloatArray:
        """E[navigation reward of the delivery | true i, served j], [n, n].

        ``rmax * (2 T^D[i, j] - 1) - step_cost * E[moves]``, where the moves are those of
        shop->room_j, then (if it arrived and j was wrong) room_j->shop and shop->room_i.
        """
        rooms = [r[1] if isinstance(r, tuple | list) else r.room for r in requests]
        td = self.delivery_success(requests)
        out_steps = np.array([self.steps[(SHOP, g)] for g in rooms])
        back_steps = np.array([self.steps[(g, SHOP)] for g in rooms])
        p_out = np.array([self.p(SHOP, g) for g in rooms])
        p_back = np.array([self.p(g, SHOP) for g in rooms])
        wrong = (out_steps[None, :] + p_out[None, :] * back_steps[None, :]
                 + (p_out * p_back)[None, :] * out_steps[:, None])
        moves = np.where(np.eye(len(rooms), dtype=bool), out_steps[None, :], wrong)
        return np.asarray(self.rmax * (2 * td - 1) - self.step_cost * moves)

    def serve_extra(self, requests: Sequence[Any],
                    wrong_penalty: float = WRONG_SERVE_PENALTY) -> FloatArray:
        """What the dialog POMDP adds to the paper's serve reward, [n, n].

        The expected navigation reward (`serve_navigation_reward`) minus `wrong_penalty` off
        the diagonal (a wrong serve).
        """
        nav = self.serve_navigation_reward(requests)
        return np.asarray(nav - wrong_penalty * (1.0 - np.eye(len(requests))))


def _tasks(office: OfficeMap) -> list[tuple[str, str]]:
    rooms = list(office.rooms)
    return [(SHOP, r) for r in rooms] + [(r, SHOP) for r in rooms]


def from_mdp(office: OfficeMap, mdp_of_goal: Mapping[str, GridMDP], source: str,
             horizon: int = HORIZON) -> NavKnowledge:
    """Plan every shop<->room task on the given MDPs (one per goal region) and score it.

    The legs are planned for what a delivery stakes on them (`reasoning.construction.DELIVERY_LEG`),
    the same policies as the knowledge base's P^N; `rmax` and `step_cost` stay the task's own,
    the navigation reward that `bench table1` reports.
    """
    geometry = next(iter(mdp_of_goal.values())).geometry
    policies: dict[str, npt.NDArray[np.int64]] = {}
    success: dict[tuple[str, str], float] = {}
    steps: dict[tuple[str, str], float] = {}
    for start, goal in _tasks(office):
        mdp = mdp_of_goal[goal]
        if goal not in policies:
            policies[goal] = DELIVERY_LEG.policy(mdp, tol=1e-4).astype(np.int64)
        a, b = office.region(start).anchor, office.region(goal).anchor
        success[(start, goal)] = success_probability(mdp, policies[goal], a, b, horizon)
        steps[(start, goal)] = expected_moves(mdp, policies[goal], a, b, horizon)
    first = next(iter(mdp_of_goal.values()))
    return NavKnowledge(source, geometry, success, policies, steps, first.rmax, first.step_cost)


def expected_moves(mdp: GridMDP, policy: npt.NDArray[np.int64], start: tuple[int, int],
                   goal: tuple[int, int], horizon: int) -> float:
    """Expected moves from `start` until the goal, the failure sink or the horizon."""
    g = mdp.geometry
    s0, sg = g.state(start), g.state(goal)
    if s0 == sg:
        return 0.0
    nxt, p = mdp.transition_matrix(np.asarray(policy))
    dist = np.zeros(mdp.n_states)
    dist[s0] = 1.0
    total = 0.0
    flat = nxt.ravel()
    for _ in range(int(horizon)):
        running = float(dist.sum())
        if running < 1e-12:
            break
        total += running
        dist = np.bincount(flat, weights=(dist[:, None] * p).ravel(),
                           minlength=mdp.n_states).astype(np.float64)
        dist[sg] = 0.0
        dist[g.fail] = 0.0
    return float(total)


def from_simulator(office: OfficeMap, br: float, horizon: int = HORIZON) -> NavKnowledge:
    """The converged model of a world with blocking rate `br` (the simulator's outcome table)."""
    world = office.with_blocking_rate(br)
    geometry = GridGeometry.from_free(world.free)
    table = outcome_table(world)
    probs = table[geometry.cells[:, 1], geometry.cells[:, 0]]
    goals = {g for _, g in _tasks(office)}
    mdps = {g: GridMDP.from_outcomes(geometry, probs, goal=world.region(g).anchor)
            for g in goals}
    return from_mdp(world, mdps, f"simulator outcome table at br={br:g} (converged model)",
                    horizon)


def from_kb(kb: Any, office: OfficeMap, source: str, horizon: int = HORIZON) -> NavKnowledge:
    """The knowledge base's Procedure-2 navigation model (learned pr-atoms) and its T^D."""
    base = kb.navigation_model()
    goals = {g for _, g in _tasks(office)}
    mdps = {g: base.with_goal(office.region(g).anchor) for g in goals}
    k = from_mdp(office, mdps, source, horizon)
    td = np.asarray(kb.delivery_success(), dtype=np.float64)
    return NavKnowledge(k.source, k.geometry, k.success, k.policies, k.steps, k.rmax,
                        k.step_cost, td)


class GridNavigator:
    """Runs the robot's policies in the true grid simulator (a `BatchNavigator`/`Navigator`)."""

    def __init__(self, world: OfficeMap, knowledge: NavKnowledge, rng: np.random.Generator,
                 max_steps: int = HORIZON) -> None:
        """Create the navigator.

        Args:
            world: The true office (its blocking rate is the one simulated).
            knowledge: The robot's policies.
            rng: Source of every draw.
            max_steps: Step limit of a task (truncation counts as failure).
        """
        self.world = world
        self.knowledge = knowledge
        self.sim = GridSimulator(world, rng=rng, max_steps=max_steps)

    def navigate_batch(self, start: str, goal: str, n: int) -> NavBatch:
        """Run `n` tasks from region `start` to region `goal`."""
        policy = self.knowledge.policies[goal]
        geo = self.knowledge.geometry
        cells = self.sim.reset_batch(self.world.region(start).anchor,
                                     self.world.region(goal).anchor, n)
        success = np.zeros(n, dtype=bool)
        steps = np.zeros(n, dtype=np.int64)
        reward = np.zeros(n)
        active = np.ones(n, dtype=bool)
        while active.any():
            acts = policy[geo.states(cells)]
            out = self.sim.step_batch(acts)
            steps += active
            reward += out.reward
            success |= out.terminated & active & (out.outcome != 4)
            cells = out.cells
            active = self.sim.batch_active
        return NavBatch(success, steps, steps.astype(np.float64) * self.sim.step_cost, reward)

    def navigate(self, start: str, goal: str) -> NavOutcome:
        """Run one task."""
        b = self.navigate_batch(start, goal, 1)
        return NavOutcome(bool(b.success[0]), int(b.steps[0]), float(b.cost[0]),
                          float(b.reward[0]))


@functools.lru_cache(maxsize=4)
def _office(path: str | None) -> OfficeMap:
    from sim_world.office_map import load_map

    return load_map(path)


@functools.lru_cache(maxsize=4)
def _kb(path: str | None, kb_paths: tuple[str, ...]) -> Any:
    from reasoning.kb import KnowledgeBase

    return KnowledgeBase.load(_office(path), [Path(p) for p in kb_paths])


#: The default map with every route through a blocking area (see the file's header).
PAPER_ROUTES_MAP = Path(__file__).with_name("maps") / "office_paper_routes.toml"

#: `PAPER_ROUTES_MAP` with a second shop door, so that some routes have a longer way round a
#: blocking area (see the file's header).
PAPER_DETOURS_MAP = Path(__file__).with_name("maps") / "office_paper_detours.toml"

#: `PAPER_DETOURS_MAP` with detours of different lengths, so that route switches lie on both
#: sides of the static robot's br 0.3 (see the file's header).
PAPER_SWITCHES_MAP = Path(__file__).with_name("maps") / "office_paper_switches.toml"

#: The dialog experiments' default office; `--map` overrides it.
EXPERIMENTS_MAP = PAPER_SWITCHES_MAP


def office_of(ctx: Any) -> OfficeMap:
    """The experiment's office map: `--map`, else `EXPERIMENTS_MAP` (cached per path).

    With `--trap` (a sensitivity run) the walkers trap that share of their blocks instead.
    """
    path = ctx.settings.map_path
    office = _office(str(EXPERIMENTS_MAP if path is None else path))
    return office if ctx.trap is None else office.with_trap(ctx.trap)


def kb_of(ctx: Any) -> Any:
    """The experiment's knowledge base without learned state (requests and prior)."""
    path = ctx.settings.map_path
    return _kb(str(EXPERIMENTS_MAP if path is None else path),
               tuple(str(p) for p in ctx.settings.kb_paths))


#: Episode budget of one idle-learning session per blocking rate (R-Max converges before).
LEARN_EPISODES = 2000


@functools.lru_cache(maxsize=16)
def learned_knowledge(office: OfficeMap, br: float, seed: int,
                      kb_paths: tuple[str, ...] = ()) -> NavKnowledge:
    """The robot's navigation model after learning in a world with blocking rate `br`.

    The real pipeline: REASONING's Procedure 1 (`reasoning.learning.IdleLearner`, R-Max in
    NAV's grid simulator at `br`) writes the learned pr-atoms into a fresh knowledge base, and
    Procedure 2 (`navigation_model`, `delivery_success`) reads them back. Falls back to the
    simulator's outcome table at `br` (the model R-Max converges to) if that pipeline is not
    importable, or when the environment sets ``KRR_DIALOG_NAV=converged`` (diagnostics: the
    experiments without R-Max's estimation error).
    """
    if os.environ.get("KRR_DIALOG_NAV") == "converged":  # diagnostics: no learning error
        return from_simulator(office, br)
    try:
        from reasoning.kb import KnowledgeBase
        from reasoning.learning import IdleLearner, LearnConfig
    except ImportError:  # pragma: no cover - the pipeline is part of the project
        return from_simulator(office, br)
    world = office.with_blocking_rate(br)
    with tempfile.TemporaryDirectory(prefix="krr-dialog-learn-") as tmp:
        kb = KnowledgeBase.load(world, [Path(p) for p in kb_paths], Path(tmp))
        report = IdleLearner(kb, np.random.default_rng([seed, round(br * 1000)]),
                             LearnConfig(episodes=LEARN_EPISODES)).run()
        source = (f"R-Max in the grid simulator at br={br:g} ({len(report.episodes)} episodes, "
                  f"{report.ended}) -> P-log knowledge base -> Procedure 2")
        return from_kb(kb, world, source)

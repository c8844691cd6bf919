"""The delivery experiments' world: the robot's navigation knowledge per br, and the simulator.

The robot's `NavKnowledge` (`assistant.dialog.serve_model`) under one world comes from the real
pipeline (`learned_knowledge`: R-Max in the grid simulator, written into the P-log knowledge
base, read back through Procedure 2), or, for diagnostics without R-Max's estimation error,
from the simulator's outcome table (`from_simulator`: the model R-Max converges to).
`GridLegRunner` drives the robot's policies in the true grid simulator, many legs at once.
"""

from __future__ import annotations

import atexit
import functools
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from assistant.dialog.serve_model import (
    HORIZON,
    NavKnowledge,
    delivery_tasks,
    from_knowledge_base,
    from_mdp,
)
from bus.messages import NavResult, NavStatus
from experiments.common import BenchContext
from experiments.delivery import NavBatch
from nav.mdp import GridMDP, TaskObjective
from nav.outcomes import GridGeometry
from reasoning.construction import DELIVERY_LEG
from reasoning.kb import KnowledgeBase
from reasoning.learning import IdleLearner, LearnConfig
from reasoning.protocols import KnowledgeSource
from sim_world.grid_sim import GridSimulator, outcome_table
from sim_world.office_map import OfficeMap, load_map


def from_simulator(office: OfficeMap, br: float, horizon: int = HORIZON) -> NavKnowledge:
    """The converged model of a world with blocking rate `br` (the simulator's outcome table)."""
    world = office.with_blocking_rate(br)
    geometry = GridGeometry.from_free(world.free)
    table = outcome_table(world)
    probs = table[geometry.cells[:, 1], geometry.cells[:, 0]]
    goals = {g for _, g in delivery_tasks(office)}
    mdps = {g: GridMDP.from_outcomes(geometry, probs, goal=world.region(g).anchor)
            for g in goals}
    return from_mdp(world, mdps, f"simulator outcome table at br={br:g} (converged model)",
                    horizon)


class GridLegRunner:
    """Drives the robot's policies in the true grid simulator (a `BatchLegRunner`/`LegRunner`)."""

    def __init__(self, world: OfficeMap, knowledge: NavKnowledge, rng: np.random.Generator,
                 max_steps: int = HORIZON) -> None:
        """Create the runner.

        Args:
            world: The true office (its blocking rate is the one simulated).
            knowledge: The robot's policies.
            rng: Source of every draw.
            max_steps: Step limit of a leg (truncation counts as failure).
        """
        self.world = world
        self.knowledge = knowledge
        self.sim = GridSimulator(world, rng=rng, max_steps=max_steps)

    def navigate_batch(self, start: str, goal: str, n: int) -> NavBatch:
        """Drive `n` legs from region `start` to region `goal`."""
        policy = self.knowledge.policies[goal]
        geo = self.knowledge.geometry
        cells = self.sim.reset_batch(self.world.region(start).anchor,
                                     self.world.region(goal).anchor, n)
        success = np.zeros(n, dtype=bool)
        truncated = np.zeros(n, dtype=bool)
        steps = np.zeros(n, dtype=np.int64)
        active = np.ones(n, dtype=bool)
        while active.any():
            acts = policy[geo.states(cells)]
            out = self.sim.step_batch(acts)
            steps += active
            success |= out.terminated & active & (out.outcome != 4)
            truncated |= out.truncated
            cells = out.cells
            active = self.sim.batch_active
        return NavBatch(success, steps, steps.astype(np.float64) * self.sim.step_cost, truncated)

    def navigate(self, start: str, goal: str) -> NavResult:
        """Drive one leg (stamped 0: the experiments have no clock)."""
        b = self.navigate_batch(start, goal, 1)
        success, truncated = bool(b.success[0]), bool(b.truncated[0])
        status = (NavStatus.SUCCEEDED if success
                  else NavStatus.TRUNCATED if truncated else NavStatus.FAILED)
        message = ("" if success else "step budget used up" if truncated
                   else "trapped by walkers")
        return NavResult(stamp=0.0, task_id=f"{start}->{goal}", success=success,
                         steps=int(b.steps[0]), cost=float(b.cost[0]), status=status,
                         message=message)


@functools.lru_cache(maxsize=4)
def _office(path: str | None) -> OfficeMap:
    return load_map(path)


@functools.lru_cache(maxsize=4)
def _kb(path: str | None, kb_paths: tuple[str, ...]) -> KnowledgeBase:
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


def office_of(ctx: BenchContext) -> OfficeMap:
    """The experiment's office map: `--map`, else `EXPERIMENTS_MAP` (cached per path).

    With `--trap` (a sensitivity run) the walkers trap that share of their blocks instead.
    """
    path = ctx.settings.map_path
    office = _office(str(EXPERIMENTS_MAP if path is None else path))
    return office if ctx.trap is None else office.with_trap(ctx.trap)


def kb_of(ctx: BenchContext) -> KnowledgeSource:
    """The experiment's knowledge base without learned state (requests and prior)."""
    path = ctx.settings.map_path
    return _kb(str(EXPERIMENTS_MAP if path is None else path),
               tuple(str(p) for p in ctx.settings.kb_paths))


#: Episode budget of one idle-learning session per blocking rate (R-Max converges before).
LEARN_EPISODES = 2000


@functools.lru_cache(maxsize=16)
def _learned_state(office: OfficeMap, br: float, seed: int, kb_paths: tuple[str, ...]
                   ) -> tuple[Path, int, str]:
    """A state directory holding what R-Max learned at `br` (kept until the process exits).

    Returns the folder, the episodes practised and why the learning ended.
    """
    world = office.with_blocking_rate(br)
    state = Path(tempfile.mkdtemp(prefix="krr-dialog-learn-"))
    atexit.register(shutil.rmtree, state, True)
    kb = KnowledgeBase.load(world, [Path(p) for p in kb_paths], state)
    report = IdleLearner(kb, np.random.default_rng([seed, round(br * 1000)]),
                         LearnConfig(episodes=LEARN_EPISODES)).run()
    return state, len(report.episodes), report.ended


@functools.lru_cache(maxsize=16)
def learned_knowledge(office: OfficeMap, br: float, seed: int,
                      kb_paths: tuple[str, ...] = (),
                      objective: TaskObjective = DELIVERY_LEG) -> NavKnowledge:
    """The robot's navigation model after learning in a world with blocking rate `br`.

    The real pipeline: REASONING's Procedure 1 (`reasoning.learning.IdleLearner`, R-Max in
    NAV's grid simulator at `br`) writes the learned pr-atoms into a fresh knowledge base, and
    Procedure 2 (`navigation_model`, `delivery_success`) reads them back.
    """
    world = office.with_blocking_rate(br)
    state, episodes, ended = _learned_state(office, br, seed, kb_paths)
    kb = KnowledgeBase.load(world, [Path(p) for p in kb_paths], state)
    source = (f"R-Max in the grid simulator at br={br:g} ({episodes} episodes, "
              f"{ended}) -> P-log knowledge base -> Procedure 2")
    return from_knowledge_base(kb, world, source, objective=objective)


@dataclass(frozen=True, slots=True)
class Update:
    """What KRR-RL's learning in a changed world did (`updated_knowledge`)."""

    knowledge: NavKnowledge
    episodes: int
    """Episodes of Procedure 1 in the new world until the model converged (or the budget),
    over all sessions."""
    ended: str
    """Why the learning ended ("converged" or "episodes": the budget, `LEARN_EPISODES`)."""
    refreshes: int
    """Known pairs whose model the drift rule replaced (the refresh rule fired)."""
    forgotten: int
    """(area, factor values, move) contexts the confirmed drift made stale and forgot (summed
    over the sessions: a context forgotten twice counts twice)."""
    steps: int
    sessions: int = 1
    """Sessions of Procedure 1: a session that forgot contexts is followed by another."""


@functools.lru_cache(maxsize=16)
def updated_knowledge(office: OfficeMap, from_br: float, br: float, seed: int,
                      kb_paths: tuple[str, ...] = (),
                      objective: TaskObjective = DELIVERY_LEG) -> Update:
    """KRR-RL's model: the knowledge learned at `from_br`, updated by learning in `br`'s world.

    The robot first learns at `from_br` exactly as `learned_knowledge` does (the same seed, so
    the same counts as the static robot's); the knowledge base then stays, the world changes to
    `br`, and Procedure 1 runs again (`IdleLearner`: agents resume from the stored counts and
    the knowledge base's partial model, the drift rule of `nav.rmax` and the area
    confirmation of `reasoning.learning` refresh what changed) until every task converged or
    `LEARN_EPISODES` are spent. A session whose write-back forgot contexts has not converged:
    the forgotten cells hold no counts yet (only the drifted pairs' fresh windows, the few that
    fired), so Procedure 1 runs again from the knowledge base, re-exploring them, until a
    session forgets nothing or the budget (`LEARN_EPISODES` over all sessions) is spent.
    Procedure 2 then reads the updated pr-atoms back.
    """
    world = office.with_blocking_rate(br)
    paths = [Path(p) for p in kb_paths]
    before, _, _ = _learned_state(office, from_br, seed, kb_paths)
    with tempfile.TemporaryDirectory(prefix="krr-dialog-update-") as tmp:
        state = Path(tmp) / "state"
        shutil.copytree(before, state)
        kb = KnowledgeBase.load(world, paths, state)
        episodes = refreshes = forgotten = steps = sessions = 0
        ended = "episodes"
        while episodes < LEARN_EPISODES:
            seq = [seed, 5000 + round(br * 1000)] + ([sessions] if sessions else [])
            learner = IdleLearner(kb, np.random.default_rng(seq),
                                  LearnConfig(episodes=LEARN_EPISODES - episodes))
            report = learner.run()
            sessions += 1
            episodes += len(report.episodes)
            refreshes += sum(e.refreshed for e in report.episodes)
            forgotten += len(learner.forgotten)
            steps += report.steps
            ended = report.ended
            if not learner.forgotten or ended != "converged":
                break
        source = (f"R-Max at br={from_br:g}, then Procedure 1 at br={br:g} from that knowledge "
                  f"({episodes} episodes in {sessions} session{'s' * (sessions != 1)}, {ended}, "
                  f"the refresh rule "
                  f"fired {refreshes} times) -> P-log knowledge base -> Procedure 2")
        return Update(from_knowledge_base(kb, world, source, objective=objective),
                      episodes, ended, refreshes, forgotten, steps, sessions)


NAVIGATION_LEG = TaskObjective(rmax=100.0, gamma=0.99)
"""The navigation task's own objective (+-100 at 0.99): `--leg-stake navigation`."""

LEG_STAKES: dict[str, TaskObjective] = {"delivery": DELIVERY_LEG, "navigation": NAVIGATION_LEG}
"""`--leg-stake`: what a delivery leg (and so P^N and T^D) is planned for."""

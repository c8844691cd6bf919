"""Procedure 2 (model construction) and the dialog–navigation connection T^D.

Procedure 2 of the paper loops over every (cell v, move a, next cell v') and asks the reasoner
for M(v' | a, v) with respect to the exogenous variables. Human knowledge says the outcome of a
move depends only on the cell's *area*, the move and the factors affecting that area
(`programs/navigation.lp`), and the grid geometry (`nav.outcomes`) says which cell each outcome
leads to. So the reasoner is asked for every (area, move, factor values) outcome distribution at
once (`KnowledgeBase.context_table`, one plingo call per version of the learned knowledge) and,
for each state of knowledge about the factors, for P(factor values | evidence)
(`KnowledgeBase.key_distribution`, a small program of the factors alone); their product summed
over the factor values is the reasoned mixture (e.g. "morning or noon"), the same answer as one
P-log program holding both (`KnowledgeBase.outcome_model_single_program`, checked in the
tests). The task MDP over the endogenous variable (the robot's cell) is then filled in by
indexing those distributions with each cell's area. Exogenous variables never enter the MDP's
state, but its transition probabilities account for them.

The number of learned models is |T|^N per area affected by N factors of |T| values (one per
combination of values), not 2^(|T|·N) (one per subset of possible values, which a learner
without reasoning would need to cover every state of knowledge): `model_counts` gives both.

T^D (the paper's dialog–navigation connection): serving the right request needs one navigation
(shop to the goal room), serving a wrong one three (shop to the wrong room, back to the shop,
then shop to the right room):

    T^D[i, j] = P^N(shop, g_i)                                   if i == j
              = P^N(shop, g_j) * P^N(g_j, shop) * P^N(shop, g_i)   otherwise

where g_i is request i's room and P^N the probability of reaching the goal within the horizon
under the policy a delivery leg is planned with (`DELIVERY_LEG`; `nav.mdp.success_probability`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Protocol

import numpy as np

from nav.mdp import GridMDP, TaskObjective, success_probability
from nav.outcomes import ACTIONS, GridGeometry
from reasoning.requests import Request
from sim_world.office_map import OfficeMap

DELIVERY_LEG = TaskObjective(rmax=180.0, gamma=0.999)
"""How a leg of a delivery is planned, so P^N is the success of the route a delivery drives.

A delivery's reported reward (`experiments.delivery`) loses 360 when one of its legs fails: the
navigation's +100 becomes -100 and the dialog's +80 becomes -80. So a leg plans for arriving
at +180 and being trapped at -180, one move costing 1, and nearly undiscounted: at the task's
own 0.99, never arriving would cost the planner at most 100 moves' worth, less than a trap at
180, so a risky leg would be planned never to start. Planned at the navigation task's +-100, a
route that traps 1 % more often is worth 2 moves to the planner but 3.6 to the delivery, so a
leg would drive a risky short way that costs its delivery more than it saves. One objective
gives P^N (so T^D), the experiments' legs and the runtime's legs (docs/calibration.md)."""


class OutcomeModelLike(Protocol):
    """What `build_navigation_mdp` reads from an outcome model (`kb.OutcomeModel`)."""

    @property
    def areas(self) -> tuple[str, ...]:
        """Area names, the first axis of `probs`."""
        ...

    @property
    def moves(self) -> tuple[str, ...]:
        """Move values, the second axis of `probs`."""
        ...

    @property
    def probs(self) -> np.ndarray:
        """P(outcome | area, move) [areas, moves, outcomes]."""
        ...


def default_horizon(office: OfficeMap) -> int:
    """The step limit of a navigation task: 200 on the paper's 30x30 grid, 300 on 50x50."""
    return max(200, 6 * max(office.width, office.height))


@lru_cache(maxsize=8)
def _geometry(free_bytes: bytes, shape: tuple[int, int]) -> GridGeometry:
    return GridGeometry.from_free(np.frombuffer(free_bytes, dtype=bool).reshape(shape))


def geometry(office: OfficeMap) -> GridGeometry:
    """The state numbering and move targets of the office's free cells (cached)."""
    free = np.ascontiguousarray(office.free, dtype=bool)
    return _geometry(free.tobytes(), free.shape)


def cell_area_index(office: OfficeMap, areas: Sequence[str]) -> np.ndarray:
    """Index into `areas` of each free cell's area, int [n_cells] in `geometry` state order."""
    g = geometry(office)
    lookup = np.array([list(areas).index(a) for a in office.area_names])
    return np.asarray(lookup[office.area_grid[g.cells[:, 1], g.cells[:, 0]]])


def build_navigation_mdp(office: OfficeMap, model: OutcomeModelLike,
                         goal: tuple[int, int] | None = None) -> GridMDP:
    """The task-oriented MDP over the robot's cell from reasoned outcome distributions.

    Args:
        office: the map (geometry and areas only; never its true dynamics).
        model: per-(area, move) outcome distributions (`KnowledgeBase.outcome_model`).
        goal: the goal cell, or None (set it later with `GridMDP.with_goal`).
    """
    order = [model.moves.index(m.value) for m in ACTIONS]
    probs = np.asarray(model.probs)[:, order, :]  # [areas, A, O] in nav's action order
    per_cell = probs[cell_area_index(office, model.areas)]  # [n_cells, A, O]
    return GridMDP.from_outcomes(geometry(office), per_cell, goal=goal)


@dataclass(frozen=True, slots=True)
class NavigationTable:
    """P^N between the shop and every room under one state of knowledge about the factors."""

    to_room: Mapping[str, float]
    """P^N(shop, room)."""
    to_shop: Mapping[str, float]
    """P^N(room, shop)."""
    horizon: int


def navigation_success(mdp: GridMDP, start: tuple[int, int], goal: tuple[int, int],
                       horizon: int, objective: TaskObjective = DELIVERY_LEG) -> float:
    """P^N(start, goal): P(reach `goal` within `horizon`) under the policy for `objective`.

    The objective is a delivery leg's by default (`DELIVERY_LEG`).
    """
    task = mdp.with_goal(goal)
    policy = objective.policy(task)
    return float(success_probability(task, policy, start, goal, horizon))


def navigation_table(office: OfficeMap, mdp: GridMDP, rooms: Sequence[str],
                     horizon: int | None = None,
                     objective: TaskObjective = DELIVERY_LEG) -> NavigationTable:
    """P^N(shop, room) and P^N(room, shop) for each room (one value iteration per goal)."""
    h = default_horizon(office) if horizon is None else int(horizon)
    shop = office.shop.anchor
    to_room = {r: navigation_success(mdp, shop, office.region(r).anchor, h, objective)
               for r in rooms}
    back = mdp.with_goal(shop)
    policy = objective.policy(back)
    to_shop = {r: float(success_probability(back, policy, office.region(r).anchor, shop, h))
               for r in rooms}
    return NavigationTable(to_room, to_shop, h)


def delivery_matrix(requests: Sequence[Request], table: NavigationTable) -> np.ndarray:
    """T^D[i, j] = P(fulfil request i | serve request j), shape (n, n) (module docstring)."""
    to_room = np.array([table.to_room[r.room] for r in requests])
    to_shop = np.array([table.to_shop[r.room] for r in requests])
    wrong = (to_room * to_shop)[None, :] * to_room[:, None]  # [i, j]: serve j, then redo i
    td = wrong.copy()
    np.fill_diagonal(td, to_room)
    return np.asarray(td)


def model_counts(office: OfficeMap) -> dict[str, int]:
    """How many outcome models each approach must learn, per the paper's complexity argument.

    ``krr_rl``: per area, one model per combination of the values of the factors affecting it
    (|T|^N). ``rl_only``: per area, one model per combination of *subsets* of those values
    (2^(|T|·N)): what a learner without reasoning needs to cover every state of knowledge
    ("morning or noon", ...). Empty subsets are counted too, as in the paper's formula.
    """
    krr, naive = 0, 0
    for area in office.area_names:
        sizes = [len(f.values) for f in office.factors if area in f.affects]
        krr += math.prod(sizes)
        naive += 2 ** sum(sizes)
    return {"krr_rl": krr, "rl_only": naive}

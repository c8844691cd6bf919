"""What the dialog knows about navigation: P^N and T^D, expected moves and the serve reward.

A `NavKnowledge` is the robot's navigation model as its dialog sees it: the success rate P^N of
every shop<->room task (which gives T^D), the expected moves of each and the navigation policy
per goal. `from_knowledge_base` reads it from the P-log knowledge base (Procedure 2 over the
learned pr-atoms); `from_mdp` plans it on any task MDPs. The serve reward the dialog POMDP adds
to the paper's ``80 T^D - 80 (1 - T^D)`` (`NavKnowledge.serve_extra`) is defined here, once,
for the runtime and the experiments alike.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from assistant.dialog.kb_model import delivery_success_matrix
from assistant.dialog.scaled_model import RoomServe
from nav.mdp import GridMDP, TaskObjective, success_probability
from nav.outcomes import GridGeometry
from reasoning.construction import DELIVERY_LEG
from reasoning.protocols import KnowledgeSource
from sim_world.map_model import SHOP, OfficeMap

FloatArray = npt.NDArray[np.float64]

HORIZON = 200
"""Steps a navigation task may take (the paper's small-domain limit)."""

WRONG_SERVE_PENALTY = 40.0
"""Extra cost of serving a wrong request in the dialog POMDP (not part of the reported reward).

Half the paper's failure penalty. The paper's reward alone, with its assumption that the second
dialog is correct, makes a wrong serve cost only the risk and the moves of the extra legs, so a
serve to an easy room is a cheap bet even on a flat belief. A person handed the wrong item waits
for a second trip and a second dialog; this term charges for that. docs/calibration.md states
the choice; `bench` results with other values are in docs/results.md."""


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
        out_steps, wrong = self.serve_moves(rooms)
        moves = np.where(np.eye(len(rooms), dtype=bool), out_steps[None, :], wrong)
        return np.asarray(self.rmax * (2 * td - 1) - self.step_cost * moves)

    def serve_moves(self, rooms: Sequence[str]) -> tuple[FloatArray, FloatArray]:
        """Expected moves of a serve to room j: (right [m], wrong [m, m]).

        Right: shop->room_j. Wrong, the true room being i ([i, j]): shop->room_j, then, if it
        arrived, room_j->shop, and if it got back, shop->room_i.
        """
        out_steps = np.array([self.steps[(SHOP, g)] for g in rooms])
        back_steps = np.array([self.steps[(g, SHOP)] for g in rooms])
        p_out = np.array([self.p(SHOP, g) for g in rooms])
        p_back = np.array([self.p(g, SHOP) for g in rooms])
        wrong = (out_steps[None, :] + p_out[None, :] * back_steps[None, :]
                 + (p_out * p_back)[None, :] * out_steps[:, None])
        return out_steps, wrong

    def serve_extra(self, requests: Sequence[Any],
                    wrong_penalty: float = WRONG_SERVE_PENALTY) -> FloatArray:
        """What the dialog POMDP adds to the paper's serve reward, [n, n].

        The expected navigation reward (`serve_navigation_reward`) minus `wrong_penalty` off
        the diagonal (a wrong serve).
        """
        nav = self.serve_navigation_reward(requests)
        return np.asarray(nav - wrong_penalty * (1.0 - np.eye(len(requests))))


def room_serve(room_of: npt.NDArray[np.int64], rooms: Sequence[str],
               success: Callable[[str, str], float], nav: NavKnowledge | None = None, *,
               success_reward: float = 80.0, failure_penalty: float = 80.0,
               wrong_penalty: float = WRONG_SERVE_PENALTY) -> RoomServe:
    """The dialog's serve rewards by room, without an [n, n] array (`scaled_model.RoomServe`).

    The same numbers as `pomdp.build_model`'s ``success_reward T^D - failure_penalty (1 - T^D)``
    plus `NavKnowledge.serve_extra` (when `nav` is given; else the paper's reward alone), with
    T^D from `success` (P^N(start, goal)) as `kb_model.delivery_success_matrix` builds it: a
    right serve drives shop->room_j; a wrong one shop->room_j, back, then shop->room_i.

    Args:
        room_of: [n] each request's room index into `rooms`.
        rooms: The room names.
        success: P^N(start, goal) between "shop" and a room.
        nav: The navigation model whose expected moves and R_max the reward counts, or None.
        success_reward: Reward of a fulfilled serve.
        failure_penalty: Penalty of an unfulfilled serve.
        wrong_penalty: `serve_extra`'s charge for a wrong serve (with `nav` only).
    """
    to = np.array([float(success(SHOP, r)) for r in rooms])
    back = np.array([float(success(r, SHOP)) for r in rooms])
    td_right = np.clip(to, 0.0, 1.0)
    td_wrong = np.clip(to[:, None] * (to * back)[None, :], 0.0, 1.0)       # [r_i, r_j]
    right = (success_reward + failure_penalty) * td_right - failure_penalty
    wrong = (success_reward + failure_penalty) * td_wrong - failure_penalty
    if nav is not None:
        out_s, moves = nav.serve_moves(rooms)
        right = right + nav.rmax * (2 * td_right - 1) - nav.step_cost * out_s
        wrong = wrong + nav.rmax * (2 * td_wrong - 1) - nav.step_cost * moves - wrong_penalty
    return RoomServe(np.asarray(room_of, dtype=np.int64), right[room_of], wrong)


def delivery_tasks(office: OfficeMap) -> list[tuple[str, str]]:
    """Every leg a delivery can drive: shop -> room, then room -> shop, in the map's order."""
    rooms = list(office.rooms)
    return [(SHOP, r) for r in rooms] + [(r, SHOP) for r in rooms]


def from_mdp(office: OfficeMap, mdp_of_goal: Mapping[str, GridMDP], source: str,
             horizon: int = HORIZON, objective: TaskObjective = DELIVERY_LEG) -> NavKnowledge:
    """Plan every shop<->room task on the given MDPs (one per goal region) and score it.

    The legs are planned for what a delivery stakes on them (`objective`, by default
    `reasoning.construction.DELIVERY_LEG`, the same policies as the knowledge base's P^N); `rmax`
    and `step_cost` stay the task's own, the navigation reward that `bench table1` reports.
    """
    geometry = next(iter(mdp_of_goal.values())).geometry
    policies: dict[str, npt.NDArray[np.int64]] = {}
    success: dict[tuple[str, str], float] = {}
    steps: dict[tuple[str, str], float] = {}
    for start, goal in delivery_tasks(office):
        mdp = mdp_of_goal[goal]
        if goal not in policies:
            policies[goal] = objective.policy(mdp, tol=1e-4).astype(np.int64)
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


def from_knowledge_base(kb: KnowledgeSource, office: OfficeMap, source: str,
                        horizon: int = HORIZON, objective: TaskObjective = DELIVERY_LEG,
                        *, with_td: bool = True) -> NavKnowledge:
    """The knowledge base's Procedure-2 navigation model (learned pr-atoms) and its T^D.

    With another `objective` than `DELIVERY_LEG` the legs are planned for it and T^D is built
    from their P^N (the knowledge base's T^D is planned for `DELIVERY_LEG`). `with_td=False`
    leaves the [n, n] T^D out (the scaled dialog reads P^N per room instead).
    """
    base = kb.navigation_model()
    goals = {g for _, g in delivery_tasks(office)}
    mdps = {g: base.with_goal(office.region(g).anchor) for g in goals}
    k = from_mdp(office, mdps, source, horizon, objective)
    if objective != DELIVERY_LEG or not with_td:
        return k
    td = np.asarray(kb.delivery_success(), dtype=np.float64)
    return NavKnowledge(k.source, k.geometry, k.success, k.policies, k.steps, k.rmax,
                        k.step_cost, td)

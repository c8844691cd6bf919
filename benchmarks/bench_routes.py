"""Which routes the table1 robots drive: static (model learned at br 0.3) vs KRR-RL (learned at br).

For every shop<->room task and blocking rate, the route each robot's navigation policy takes
(the blocking areas its intended moves cross and its length), and its true success P and
expected moves E in the true world at that br. Identical routes mean only the dialogs can make
Table 1's rewards differ.

    .venv/bin/python benchmarks/bench_routes.py [--map FILE] [--converged] [--seed 0]

--converged uses the simulator's outcome table (the model R-Max converges to) instead of the
real pipeline (R-Max -> P-log knowledge base -> Procedure 2, about 10 s per br).
"""

from __future__ import annotations

import argparse

import numpy as np

from assistant.dialog import serve_model
from experiments import dialog_world as dw
from nav.mdp import GridMDP, success_probability
from nav.outcomes import ACTIONS, GridGeometry
from sim_world.grid_sim import outcome_table
from sim_world.map_model import SHOP
from sim_world.office_map import OfficeMap, load_map


def route(office: OfficeMap, geo: GridGeometry, policy: np.ndarray, a: tuple[int, int],
          b: tuple[int, int]) -> tuple[int, str]:
    """Length and blocking areas of the policy's intended path from a to b."""
    cur, n, areas = a, 0, []
    while cur != b and n < 400:
        area = office.area_of(cur)
        if any(ba.name == area for ba in office.blocking_areas) and area not in areas[-1:]:
            areas.append(area)
        dx, dy = ACTIONS[int(policy[geo.state(cur)])].delta
        cur, n = (cur[0] + dx, cur[1] + dy), n + 1
    return n, "+".join(areas) or "-"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--map", default=str(dw.EXPERIMENTS_MAP))
    ap.add_argument("--converged", action="store_true")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    office = load_map(args.map)

    def knowledge(br: float) -> serve_model.NavKnowledge:
        if args.converged:
            return dw.from_simulator(office, br)
        return dw.learned_knowledge(office, br, args.seed)

    static = knowledge(0.3)
    differ = 0
    for br in (0.1, 0.5, 0.7):
        krr = knowledge(br)
        world = office.with_blocking_rate(br)
        geo = GridGeometry.from_free(world.free)
        probs = outcome_table(world)[geo.cells[:, 1], geo.cells[:, 0]]
        print(f"== true br {br:g}")
        for room in office.rooms:
            for s, g in ((SHOP, room), (room, SHOP)):
                a, b = world.region(s).anchor, world.region(g).anchor
                mdp = GridMDP.from_outcomes(geo, probs, goal=b)
                cols = []
                for name, k in (("static", static), ("krr-rl", krr)):
                    pol = k.policies[g]
                    n, areas = route(world, geo, pol, a, b)
                    p = success_probability(mdp, pol, a, b, serve_model.HORIZON)
                    e = serve_model.expected_moves(mdp, pol, a, b, serve_model.HORIZON)
                    cols.append((name, n, areas, p, e))
                same = cols[0][1:3] == cols[1][1:3]
                differ += not same
                print(f"  {s:>5}->{g:<5} " + " | ".join(
                    f"{nm}: {ar} {n} moves, P {p:.3f}, E {e:.1f}" for nm, n, ar, p, e in cols)
                    + ("" if same else "   <- routes differ"))
    print(f"{differ} of {3 * 2 * len(office.rooms)} (br, task) pairs drive different routes")


if __name__ == "__main__":
    main()

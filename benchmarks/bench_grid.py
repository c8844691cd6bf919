"""Grid simulator and planner speed: batched episodes vs a plain per-episode Python loop, and
value iteration on the 50x50 office.

    .venv/bin/python benchmarks/bench_grid.py [--episodes 5000] [--loop-episodes 2000]

Both simulators run the same task (shop -> room2, noon, step limit 200/300) under the same
policy (optimal for the true dynamics), so the work per episode is the same; the figure is
episodes per second and the ratio batch / loop. Value iteration: `nav.mdp.value_iteration` of
the true 50x50 task MDP to tol 1e-6, and one batched R-Max sweep for 100 agents.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from nav.mdp import GridMDP, value_iteration
from nav.outcomes import GridGeometry
from nav.rmax import RMaxAgent, RMaxConfig
from sim_world.grid_sim import MOVES, GridSimulator, outcome_table
from sim_world.office_map import default_map_path, load_map

FACTORS = {"time": "noon"}


def task(size: str):
    office = load_map(default_map_path(size))
    geo = GridGeometry.from_free(office.free)
    table = outcome_table(office, FACTORS)[geo.cells[:, 1], geo.cells[:, 0]]
    goal = office.rooms["room2"].anchor
    mdp = GridMDP.from_outcomes(geo, table, goal=goal)
    t = time.perf_counter()
    _, pi = value_iteration(mdp, gamma=0.99, tol=1e-6)
    vi_s = time.perf_counter() - t
    return office, geo, goal, pi, vi_s


def batch_eps(office, geo, goal, pi, horizon: int, n: int, seed: int) -> tuple[float, float]:
    sim = GridSimulator(office, FACTORS, np.random.default_rng(seed), max_steps=horizon)
    t = time.perf_counter()
    cells = sim.reset_batch(office.shop.anchor, goal, n)
    success = np.zeros(n, dtype=bool)
    while sim.batch_active.any():
        active = sim.batch_active
        res = sim.step_batch(pi[geo.states(cells)])
        success |= active & res.terminated & (res.cells == np.array(goal)).all(axis=1)
        cells = res.cells
    return n / (time.perf_counter() - t), float(success.mean())


def loop_eps(office, geo, goal, pi, horizon: int, n: int, seed: int) -> tuple[float, float]:
    sim = GridSimulator(office, FACTORS, np.random.default_rng(seed), max_steps=horizon)
    wins = 0
    t = time.perf_counter()
    for _ in range(n):
        cell = sim.reset(office.shop.anchor, goal)
        while True:
            step = sim.step(MOVES[int(pi[geo.state(cell)])])
            cell = step.cell
            if step.terminated or step.truncated:
                wins += step.terminated and cell == goal
                break
    return n / (time.perf_counter() - t), wins / n


def rmax_sweep_ms(size: str, agents: int = 100) -> float:
    office = load_map(default_map_path(size))
    geo = GridGeometry.from_free(office.free)
    # every pair known (3 samples each) so the sweep covers the whole map: the worst case
    counts = np.zeros((geo.n_cells, 4, 5), dtype=np.int32)
    counts[..., 0] = 2
    counts[..., 3] = 1
    cfg = RMaxConfig(m_known=3, max_sweeps=20, tol=0.0)
    agent = RMaxAgent(geo, office.rooms["room2"].anchor, cfg, n=agents, prior_counts=counts)
    t = time.perf_counter()
    agent.plan()
    return (time.perf_counter() - t) / agent.sweeps * 1000


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=5000, help="batched episodes per grid")
    ap.add_argument("--loop-episodes", type=int, default=2000, help="Python-loop episodes")
    args = ap.parse_args()
    for size, horizon in (("small", 200), ("large", 300)):
        office, geo, goal, pi, vi_s = task(size)
        b, bs = batch_eps(office, geo, goal, pi, horizon, args.episodes, 1)
        lp, ls = loop_eps(office, geo, goal, pi, horizon, args.loop_episodes, 2)
        label = f"{office.width}x{office.height}"
        print(f"{label}: batch {b:,.0f} episodes/s (success {bs:.3f}), per-episode loop "
              f"{lp:,.0f} episodes/s (success {ls:.3f}); ratio batch/loop {b / lp:.1f}x")
        print(f"{label}: value iteration of the true task MDP ({geo.n_cells} cells, tol 1e-6) "
              f"{vi_s * 1000:.1f} ms; batched R-Max sweep, 100 agents, all known "
              f"{rmax_sweep_ms(size):.1f} ms")


if __name__ == "__main__":
    main()

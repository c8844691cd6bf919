"""Procedure 2 speed: building the 50x50 task MDP for three times of day, ours vs the naive path.

Ours: one plingo call per state of knowledge about the factors (every (area, move) outcome
distribution at once, the dependency structure of navigation.lp), then numpy indexing by each
cell's area. Naive: the paper's Procedure 2 taken literally, one plingo query per
(cell, action, next cell) on a cell-specific program (as small as possible: the area and move
are facts, and the unchanging knowledge part stays translated between queries); we time a
random sample of those queries (no answer is cached: each program differs) and extrapolate.

    .venv/bin/python benchmarks/bench_model_construction.py [--map large] [--sample 40]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from nav.outcomes import ACTIONS, OUTCOMES
from reasoning import plingo_adapter
from reasoning.construction import build_navigation_mdp, geometry, model_counts
from reasoning.kb import KnowledgeBase
from reasoning.learning import IdleLearner, LearnConfig
from sim_world.office_map import default_map_path, load_map

SETTINGS = ({"time": ["morning"]}, {"time": ["noon"]}, {"time": ["afternoon"]})


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--map", default="large", help="small | large | a map file")
    ap.add_argument("--sample", type=int, default=40, help="naive queries to time")
    ap.add_argument("--episodes", type=int, default=100, help="learning episodes first")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    path = default_map_path(args.map) if args.map in ("small", "large") else Path(args.map)
    office = load_map(path)
    with tempfile.TemporaryDirectory() as state:
        kb = KnowledgeBase.load(office, state_dir=Path(state))
        t = time.perf_counter()
        IdleLearner(kb, np.random.default_rng(0), LearnConfig(episodes=args.episodes)).run()
        learn_s = time.perf_counter() - t
        n_ctx = len(kb.learned().known())
        g = geometry(office)

        # ours: cold (cache cleared) builds of the three times of day
        totals, cpu = [], []
        for _ in range(args.repeats):
            plingo_adapter.cache_clear()
            t, c = time.perf_counter(), time.process_time()
            for ev in SETTINGS:
                mdp = kb.navigation_model(ev)
            totals.append(time.perf_counter() - t)
            cpu.append(time.process_time() - c)
        ours = float(np.median(totals))
        ours_cpu = float(np.median(cpu))
        # warm: the learned context table is reasoned once per knowledge version; a further
        # state of knowledge about the factors costs only the small factor program
        warm = []
        for _ in range(args.repeats):
            plingo_adapter.cache_clear(translations=False)
            kb.context_table()
            t = time.perf_counter()
            for ev in SETTINGS:
                kb.navigation_model(ev)
            warm.append(time.perf_counter() - t)
        warm_s = float(np.median(warm))
        plingo_adapter.cache_clear()
        t = time.perf_counter()
        kb.context_table()
        table_s = time.perf_counter() - t
        model = kb.outcome_model(SETTINGS[0])
        t = time.perf_counter()
        build_navigation_mdp(office, model)
        index_s = time.perf_counter() - t
        plingo_adapter.cache_clear(translations=False)
        kb.context_table()
        t = time.perf_counter()
        mixed = kb.navigation_model({"time": ["morning", "noon"]})
        mixed_s = time.perf_counter() - t
        plingo_adapter.cache_clear()
        t = time.perf_counter()
        kb.outcome_model_single_program({"time": ["morning", "noon"]})
        single_s = time.perf_counter() - t

        # naive: one query per (cell, action, next cell) on a cell-specific program
        rng = np.random.default_rng(1)
        # the naive program is as small as it can be: the device attributes become facts,
        # so each query enumerates only |T| x outcomes worlds
        base = "\n".join(ln for ln in kb.navigation_program(
            kb._check_evidence(SETTINGS[0])).splitlines()
            if not ln.startswith(("&random { at_area", "&random { act_move"))) + "\n"
        samples = []
        for _ in range(args.sample):
            s = int(rng.integers(g.n_cells))
            a = int(rng.integers(len(ACTIONS)))
            o = int(rng.integers(len(OUTCOMES) - 1))
            x, y = g.cell(s)
            area = office.area_of((x, y))
            move = ACTIONS[a].value
            nx, ny = g.cell(int(g.next_state[s, a, o]))
            prog = (base, f"cell(c{x}_{y}). in_area(c{x}_{y},{area}).\n"
                    f"at_area({area}). act_move({move}).\n"
                    f"goes(c{x}_{y},{move},c{nx}_{ny}) :- "
                    f"next({area},{move},{OUTCOMES[o].value}).\n")
            plingo_adapter.cache_clear(translations=False)  # the knowledge part stays parsed
            t = time.perf_counter()
            plingo_adapter.query(prog, [f"goes(c{x}_{y},{move},c{nx}_{ny})"], origin="naive")
            samples.append(time.perf_counter() - t)
        per_query = float(np.mean(samples))
        n_reach = int(sum(len(set(g.next_state[s, a].tolist())) for s in range(g.n_cells)
                          for a in range(len(ACTIONS))))
        n_all = g.n_cells * len(ACTIONS) * g.n_cells
        naive_reach = per_query * n_reach * len(SETTINGS)
        naive_all = per_query * n_all * len(SETTINGS)
        counts = model_counts(office)

    print(f"map {office.name} {office.width}x{office.height}: {g.n_cells} free cells, "
          f"{len(office.area_names)} areas, {n_ctx} learned contexts "
          f"(after {args.episodes} learning episodes, {learn_s:.1f} s)")
    print(f"ours: task MDPs for 3 time settings, cold after a knowledge update {ours:.3f} s "
          f"wall, {ours_cpu:.3f} s CPU (median of {args.repeats}; target < 0.5 s), of which "
          "the learned context table "
          f"(1 plingo call per knowledge version) {table_s:.3f} s; with the table reasoned: "
          f"{warm_s:.3f} s for the 3; numpy construction {index_s * 1e3:.1f} ms per MDP; "
          f"'morning or noon' mixture {mixed_s:.3f} s (as one P-log program: {single_s:.3f} s)")
    print(f"naive: {per_query * 1e3:.1f} ms per plingo query (mean of {args.sample} cold)")
    print(f"  x {n_reach} (cell, action, reachable next cell) x 3 settings = {naive_reach:.0f} s "
          f"-> ratio {naive_reach / ours:.0f}x")
    print(f"  x {n_all} (cell, action, any next cell, Procedure 2 literally) x 3 = "
          f"{naive_all / 3600:.0f} h -> ratio {naive_all / ours:.2e}x")
    print(f"learned outcome models: KRR-RL |T|^N per area = {counts['krr_rl']}, "
          f"RL-only 2^(|T|N) per area = {counts['rl_only']}")
    assert mdp.n_states == mixed.n_states


if __name__ == "__main__":
    main()

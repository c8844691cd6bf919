"""What a map costs the robot's knowledge: grid size, R-Max learning, P^N, the request prior.

    .venv/bin/python benchmarks/bench_building.py [--map FILE] [--kb FILE] [--episodes 300]

Loads the map and the knowledge base (`--kb`, repeatable), times the request prior (plingo),
one idle-learning session of `--episodes` R-Max episodes in the grid simulator (written to a
temporary state directory, as the runtime's first practice), and the P^N table the dialog's
T^D is built from (plingo's outcome model, then value iteration per room and back). Defaults:
the building and its 50 people. docs/building.md quotes it.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from reasoning.kb import KnowledgeBase
from reasoning.learning import IdleLearner, LearnConfig
from sim_world.office_map import load_map

ROOT = Path(__file__).resolve().parents[1]


def run(map_path: str, kb_paths: list[str], episodes: int, seed: int) -> dict[str, object]:
    """Time the knowledge base's work on one map; return the figures."""
    office = load_map(map_path)
    with tempfile.TemporaryDirectory() as state:
        t0 = time.perf_counter()
        kb = KnowledgeBase.load(office, [Path(p) for p in kb_paths], Path(state))
        t_load = time.perf_counter() - t0
        t0 = time.perf_counter()
        kb.request_prior()
        t_prior = time.perf_counter() - t0
        learner = IdleLearner(kb, np.random.default_rng(seed), LearnConfig(episodes=episodes))
        t0 = time.perf_counter()
        report = learner.run()
        t_learn = time.perf_counter() - t0
        t0 = time.perf_counter()
        to_room = {r: kb.navigation_success("shop", r) for r in kb.vocabulary.rooms}
        t_pn = time.perf_counter() - t0
    return {
        "map": office.name, "grid": f"{office.width}x{office.height}",
        "free_cells": int(np.count_nonzero(office.free)), "rooms": len(office.rooms),
        "requests": len(kb.requests()),
        "kb_load_s": t_load, "prior_s": t_prior,
        "episodes": len(report.episodes), "episodes_reached": sum(e.success for e in
                                                                  report.episodes),
        "learn_s": t_learn, "pn_table_s": t_pn,
        "pn_easiest": max(to_room.items(), key=lambda kv: kv[1]),
        "pn_hardest": min(to_room.items(), key=lambda kv: kv[1]),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--map", default=str(ROOT / "sim_world" / "maps" / "building.toml"))
    ap.add_argument("--kb", action="append", default=None,
                    help="knowledge files (default: examples/building-people.lp; 'none': none)")
    ap.add_argument("--episodes", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    kbs = args.kb if args.kb is not None else [str(ROOT / "examples" / "building-people.lp")]
    kbs = [k for k in kbs if k != "none"]
    r = run(args.map, kbs, args.episodes, args.seed)
    if args.json:
        print(json.dumps(r))
        return
    print(f"{r['map']}: grid {r['grid']} ({r['free_cells']} free cells), {r['rooms']} rooms, "
          f"{r['requests']} requests")
    print(f"  knowledge base loaded in {r['kb_load_s']:.2f} s, request prior {r['prior_s']:.2f} s")
    print(f"  R-Max: {r['episodes']} episodes in {r['learn_s']:.1f} s "
          f"({r['episodes_reached']} reached their goal)")
    print(f"  P^N table (shop to every room and back) {r['pn_table_s']:.1f} s; "
          f"easiest {r['pn_easiest'][0]} {r['pn_easiest'][1]:.3f}, "
          f"hardest {r['pn_hardest'][0]} {r['pn_hardest'][1]:.3f}")


if __name__ == "__main__":
    main()

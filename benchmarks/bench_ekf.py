"""EKF localisation accuracy against the simulator's truth over a long tour with walkers active.

Target (issue 5): position RMSE under 5 cm and heading RMSE under 2 degrees over a 30-minute
simulated tour (shop -> each room -> shop, over and over) with the walkers blocking at the map's
rates; no divergence (the largest error stays far below half a cell and every task arrives).
The EKF never sees the truth: the truth is read from the world only to score it, every control
period (20 Hz).

    .venv/bin/python benchmarks/bench_ekf.py [--minutes 30] [--seed 0] [--br 0.3] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from bus.messages import NavGoal
from nav.navigator import NavStack
from sim_world.map_model import SHOP
from sim_world.office_map import load_map
from sim_world.world import OfficeWorld

POS_TARGET = 0.05
HEAD_TARGET_DEG = 2.0


def run(minutes: float, seed: int, br: float | None,
        map_path: str | None = None) -> dict[str, float]:
    """Drive the tour for `minutes` simulated minutes; return the error figures."""
    office = load_map(map_path)
    if br is not None:
        office = office.with_blocking_rate(br)
    regions = office.anchors()
    goals = [g for room in office.rooms for g in (room, SHOP)]
    pos, head = [], []
    tasks = succeeded = moves = blocked = 0
    t_wall = time.perf_counter()
    with OfficeWorld(office, np.random.default_rng(seed)) as world:
        stack = NavStack(office.free, office.cell_size, office.shop.anchor, regions)
        periods = int(minutes * 60 * world.settings.control_hz)
        k = 0
        stack.submit(NavGoal(stamp=0.0, task_id="e0", goal=goals[0]))
        for _ in range(periods):
            frame = world.advance()
            if frame.scan is not None:
                stack.on_scan(frame.scan)
            out = stack.on_odom(frame.odom)
            world.command(out.v, out.omega)
            x, y, th = world.robot.truth()
            est = stack.localizer.ekf.mean
            pos.append(math.hypot(est[0] - x, est[1] - y))
            head.append(abs(math.atan2(math.sin(est[2] - th), math.cos(est[2] - th))))
            moves += len(out.moves)
            blocked += sum(m.blocked for m in out.moves)
            for res in out.results:
                tasks += 1
                succeeded += int(res.success)
                k += 1
                stack.submit(NavGoal(stamp=frame.odom.stamp, task_id=f"e{k}",
                                     goal=goals[k % len(goals)]))
        loc = stack.localizer
        nis = np.array(loc.nis)
        sim_s = world.time
    p, h = np.array(pos), np.degrees(np.array(head))
    return {
        "sim_minutes": sim_s / 60.0, "wall_s": time.perf_counter() - t_wall,
        "pos_rmse_m": float(np.sqrt(np.mean(p**2))), "pos_max_m": float(p.max()),
        "pos_p99_m": float(np.percentile(p, 99)),
        "head_rmse_deg": float(np.sqrt(np.mean(h**2))), "head_max_deg": float(h.max()),
        "updates_accepted": loc.accepted, "updates_rejected": loc.rejected,
        "scans_unmatched": loc.no_match,
        "nis_mean": float(nis.mean()) if nis.size else math.nan,
        "nis_over_gate_share": float(np.mean(nis > loc.ekf.settings.gate)) if nis.size else 0.0,
        "tasks": tasks, "tasks_succeeded": succeeded, "moves": moves, "moves_blocked": blocked,
        "area_moves": int(sum(d[0] for d in world.walkers.draws.values())),
        "area_moves_blocked": int(sum(d[1] for d in world.walkers.draws.values())),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--br", type=float, default=None, help="override every blocking rate")
    ap.add_argument("--map", metavar="FILE", default=None,
                    help="map file (default: the embedded office), e.g. the building")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    r = run(args.minutes, args.seed, args.br, args.map)
    ok_pos = r["pos_rmse_m"] < POS_TARGET
    ok_head = r["head_rmse_deg"] < HEAD_TARGET_DEG
    diverged = r["pos_max_m"] > 0.25 or r["tasks_succeeded"] < r["tasks"]
    r.update(pos_target_met=ok_pos, head_target_met=ok_head, diverged=diverged)
    if args.json:
        print(json.dumps(r))
        return
    print(f"EKF over a {r['sim_minutes']:.0f}-minute simulated tour ({r['wall_s']:.0f} s wall), "
          f"walkers active: {r['moves_blocked']} of {r['moves']} moves blocked")
    print(f"  position RMSE {100 * r['pos_rmse_m']:.2f} cm (target < {100 * POS_TARGET:.0f} cm: "
          f"{'met' if ok_pos else 'NOT met'}), p99 {100 * r['pos_p99_m']:.2f} cm, "
          f"max {100 * r['pos_max_m']:.2f} cm")
    print(f"  heading RMSE {r['head_rmse_deg']:.3f} deg (target < {HEAD_TARGET_DEG:.0f} deg: "
          f"{'met' if ok_head else 'NOT met'}), max {r['head_max_deg']:.3f} deg")
    print(f"  scan updates: {r['updates_accepted']} accepted, {r['updates_rejected']} gated out, "
          f"{r['scans_unmatched']} unmatched; mean NIS {r['nis_mean']:.2f} (3 dof), "
          f"{100 * r['nis_over_gate_share']:.2f} % over the gate")
    share = r["area_moves_blocked"] / max(1, r["area_moves"])
    print(f"  moves from blocking-area cells: {r['area_moves']}, blocked {r['area_moves_blocked']} "
          f"({100 * share:.1f} %); blocked elsewhere: "
          f"{r['moves_blocked'] - r['area_moves_blocked']}")
    print(f"  navigation tasks: {r['tasks_succeeded']} of {r['tasks']} succeeded; "
          f"divergence: {'YES' if diverged else 'none'}")


if __name__ == "__main__":
    main()

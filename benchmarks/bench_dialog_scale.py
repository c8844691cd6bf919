"""The dialog's growth curve: flat POMDP vs summary-space manager from 30 to 7,500 requests.

`bench_dialog.py --scale` runs this. For each size (items x rooms x persons; the default office
for 30, else a generated corridor map and people file, `scale_world`) and each manager, a child
process goes the whole way `run` goes before the first dialog: load the map and the knowledge
base (plingo), the request prior (flat: the joint query; scaled: the factored one), the
navigation model and T^D of every room (the generated maps have nothing learned, so the legs are
planned on the simulator's converged model at br 0.3, `dialog_world.from_simulator`, as the
experiments do; `kb T^D` times the knowledge base's own path, `from_knowledge_base` and P^N
per room, which plans the same legs and is what `run` does), the dialog model and the solve.
It prints the time of each step, the time until the policy is ready, the child's peak RSS
(VmHWM: Python, numpy and clingo included; `base` is the peak after the first imports), the
time per turn (`DialogManager.step`: belief update, summary, next action; wall and CPU) and,
over simulated dialogs with the assumed speech channel (`ObservationParams()`), mean reward
(the model's serve reward minus the QA cost), identification rate and QA cost. Flat is not
attempted, with the reason printed, where its [A, S, S] transition array alone would pass
`FLAT_LIMIT_GB`.

Then the paper's 30-request office as `bench table1` builds it (paper-routes map, the true
model at br 0.3 and 0.7, the simulated people's channel `SIM_PARAMS`, the wrong-serve penalty;
and at br 0.3 without the penalty, `bench_dialog.py`'s own POMDP):
mean reward of both managers over the same 5,000 simulated dialogs (`experiments.simulate`) and
the questions asked before the hardest and the easiest room.

    .venv/bin/python benchmarks/bench_dialog.py --scale [--dialogs 2000] [--sizes 3x5x2,5x30x50]
    .venv/bin/python benchmarks/bench_dialog.py --scale --office-only
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

SIZES = ((3, 5, 2), (3, 6, 10), (5, 15, 10), (5, 30, 50))
NAV_BR = 0.3
"""Blocking rate of the navigation model the dialogs' T^D comes from (`from_simulator`)."""
FLAT_LIMIT_GB = 2.0
"""Flat is not attempted where its transition array alone would need more memory than this."""


def _rss_mb() -> float:
    """This process's peak RSS in MB (VmHWM: ru_maxrss would keep the forking parent's)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024.0
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _world(items: int, rooms: int, persons: int, folder: Path) -> tuple[Path | None, list[Path]]:
    from scale_world import corridor_map, people_kb

    if (items, rooms, persons) == (3, 5, 2):
        return None, []
    return (corridor_map(rooms, folder / f"corridor{rooms}.toml"),
            [people_kb(items, rooms, persons, folder / "people.lp")])


def simulate(policy: Any, space: Any, m: int, seed: int) -> dict[str, float]:
    """m dialogs against simulated people on `space`'s channel; mean reward, identified, QA."""
    from assistant.dialog.pomdp import ActionKind

    rng = np.random.default_rng(seed)
    n = space.n
    p = space.params
    truth = rng.choice(n, size=m, p=space.prior)
    vidx = space.value_index
    sizes = [len(v) for v in space.values]
    b = np.broadcast_to(space.prior, (m, n)).copy()

    def heard_value(rows: np.ndarray, k: int) -> np.ndarray:
        mk = sizes[k]
        true_v = vidx[truth[rows], k]
        u = rng.random(rows.size)
        acc = p.accuracy_of(space.slots[k]) if mk > 1 else 1.0
        other = (true_v + rng.integers(1, max(mk, 2), rows.size)) % max(mk, 1)
        return np.where(u < p.value_unknown, -1,
                        np.where(u < p.value_unknown + (1 - p.value_unknown) * acc, true_v,
                                 other))

    def value_lik(rows: np.ndarray, k: int) -> np.ndarray:
        h = heard_value(rows, k)
        mk = sizes[k]
        acc = p.accuracy_of(space.slots[k]) if mk > 1 else 1.0
        r = (1 - p.value_unknown) * acc
        w = (1 - p.value_unknown) * (1 - acc) / max(mk - 1, 1)
        lik = np.where(vidx[None, :, k] == h[:, None], r, w)
        return np.where((h < 0)[:, None], 1.0, lik)

    for k in range(3):  # the opening names every slot through its general question's channel
        post = b * value_lik(np.arange(m), k)
        b = post / post.sum(axis=1, keepdims=True)
    asked = np.zeros(m, dtype=np.int64)
    qa = np.zeros(m)
    served = np.full(m, -1)
    active = np.ones(m, dtype=bool)
    serve0 = space.serve_index(0)
    while active.any():
        rows = np.flatnonzero(active)
        acts, _ = policy.act_batch(b[rows], asked[rows])
        done = acts >= serve0
        served[rows[done]] = acts[done] - serve0
        active[rows[done]] = False
        rows, acts = rows[~done], acts[~done]
        for a in np.unique(acts):
            sel = rows[acts == a]
            spec = space.actions[int(a)]
            k = space.slots.index(spec.slot)
            if spec.kind is ActionKind.ASK:
                lik = value_lik(sel, k)
                qa[sel] += space.ask_cost
            else:
                v = space.values[k].index(spec.value)
                right = vidx[truth[sel], k] == v
                u = rng.random(sel.size)
                yes = np.where(right, u < p.confirm_accuracy, u >= p.confirm_accuracy)
                heard = rng.random(sel.size) >= p.confirm_unknown
                match = vidx[None, :, k] == v
                lik = np.where(match == yes[:, None], p.confirm_accuracy,
                               1 - p.confirm_accuracy)
                lik = np.where(heard[:, None], lik, 1.0)
                qa[sel] += space.confirm_cost
            post = b[sel] * lik
            b[sel] = post / post.sum(axis=1, keepdims=True)
        asked[rows] += 1
    serve = space.serve
    right = served == truth
    reward = np.where(right, serve.right[served],
                      serve.wrong[serve.room_of[truth], serve.room_of[served]]) - qa
    return {"reward": float(reward.mean()), "identified": float(right.mean()),
            "qa_cost": float(qa.mean())}


def per_turn(policy: Any, space: Any, dialogs: int, seed: int) -> tuple[float, float]:
    """Mean seconds of one `DialogManager.step` along simulated single dialogs (wall, CPU)."""
    from assistant.dialog.manager import DialogManager
    from assistant.dialog.pomdp import ActionKind
    from speech.protocols import Observation, ObservationKind

    rng = np.random.default_rng(seed)
    total, cpu, turns = 0.0, 0.0, 0
    for _ in range(dialogs):
        t = space.requests[int(rng.choice(space.n, p=space.prior))]
        dm = DialogManager(policy, name_likelier=False)
        action = dm.start()
        obs = Observation(ObservationKind.VALUES, dict(zip(space.slots, t, strict=True)))
        while True:
            start, start_cpu = time.perf_counter(), time.process_time()
            action = dm.step(obs)
            total += time.perf_counter() - start
            cpu += time.process_time() - start_cpu
            turns += 1
            if action.is_serve:
                break
            spec = space.actions[action.index]
            k = space.slots.index(spec.slot)
            if spec.kind is ActionKind.ASK:
                obs = Observation(ObservationKind.VALUES, {spec.slot: t[k]})
            else:
                obs = Observation(ObservationKind.YES if t[k] == spec.value
                                  else ObservationKind.NO)
    return total / max(turns, 1), cpu / max(turns, 1)


def child(kind: str, items: int, rooms: int, persons: int, dialogs: int, seed: int) -> None:
    """One manager at one size, the whole way to ready; one JSON line on stdout."""
    from assistant.dialog.pomdp import ObservationParams, build_model
    from assistant.dialog.scaled_model import of_model
    from experiments.dialog_world import from_simulator
    from reasoning.kb import KnowledgeBase
    from sim_world.office_map import load_map

    base = _rss_mb()
    params = ObservationParams()
    steps: dict[str, float] = {}
    folder = Path(tempfile.mkdtemp(prefix="krr-scale-"))
    t0 = time.perf_counter()
    map_path, kb_paths = _world(items, rooms, persons, folder)
    office = load_map(map_path)
    kb = KnowledgeBase.load(office, kb_paths)
    steps["load"] = time.perf_counter() - t0
    if kind == "scaled":
        from assistant.dialog import scaled
        from assistant.dialog.scaled_model import build_scaled, request_grid
        from assistant.dialog.serve_model import from_knowledge_base, room_serve

        t = time.perf_counter()
        prior = kb.request_prior_factored()
        steps["prior"] = time.perf_counter() - t
        t = time.perf_counter()
        nav = from_simulator(office, NAV_BR)
        v = kb.vocabulary
        room_of = request_grid(v)[:, 1]
        serve = room_serve(room_of, list(v.rooms), nav.p, nav)
        steps["td"] = time.perf_counter() - t
        t = time.perf_counter()
        kb_nav = from_knowledge_base(kb, office, "knowledge base", with_td=False)
        room_serve(room_of, list(v.rooms), kb.navigation_success, kb_nav)
        steps["kb_td"] = time.perf_counter() - t
        t = time.perf_counter()
        space = build_scaled(v, prior, serve, params)
        steps["model"] = time.perf_counter() - t
        t = time.perf_counter()
        policy: Any = scaled.solve(space, space, np.random.default_rng(seed))
        # (`wiring.scaled_dialog_model` is these steps; they are timed one by one here)
        steps["solve"] = time.perf_counter() - t
    else:
        from assistant.dialog.policy import compute_policy

        t = time.perf_counter()
        prior = kb.request_prior()
        steps["prior"] = time.perf_counter() - t
        t = time.perf_counter()
        nav = from_simulator(office, NAV_BR)
        reqs = kb.requests()
        td, extra = nav.delivery_success(reqs), nav.serve_extra(reqs)
        steps["td"] = time.perf_counter() - t
        t = time.perf_counter()
        model = build_model(reqs, prior, td, params, vocabulary=kb.vocabulary,
                            serve_extra=extra)
        steps["model"] = time.perf_counter() - t
        t = time.perf_counter()
        policy = compute_policy(model, np.random.default_rng(seed), partial_openings=True)
        steps["solve"] = time.perf_counter() - t
        space = of_model(model)
    ready = time.perf_counter() - t0 - steps.get("kb_td", 0.0)  # kb T^D: timed, not used
    peak = _rss_mb()
    turn, turn_cpu = per_turn(policy, space, 50, seed)
    sim = simulate(policy, space, dialogs, seed + 1)
    print(json.dumps({"kind": kind, "n": space.n, "steps": steps, "ready": ready,
                      "peak_mb": peak, "base_mb": base, "turn_ms": turn * 1e3,
                      "turn_cpu_ms": turn_cpu * 1e3, **sim}))


def _run_child(kind: str, size: tuple[int, int, int], dialogs: int, seed: int
               ) -> dict[str, Any] | str:
    argv = [sys.executable, __file__, "--child", kind, *map(str, size), "--dialogs",
            str(dialogs), "--seed", str(seed)]
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parent)}
    try:
        proc = subprocess.run(argv, capture_output=True, text=True, timeout=600, check=False,
                              env=env)
    except subprocess.TimeoutExpired:
        return "did not finish within 10 minutes"
    if proc.returncode != 0:
        return f"failed: {(proc.stderr.strip().splitlines() or ['?'])[-1]}"
    out: dict[str, Any] = json.loads(proc.stdout.strip().splitlines()[-1])
    return out


def growth(sizes: tuple[tuple[int, int, int], ...], dialogs: int, seed: int) -> None:
    """The growth table (module docstring)."""
    from assistant.dialog.pomdp import flat_transition_bytes

    print(f"dialogs per size: {dialogs} (assumed speech channel), seed {seed}; load average "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print("| requests (IxRxP) | manager | load s | prior s | T^D s | model s | solve s | "
          "ready s | peak RSS MB (base) | ms/turn wall (CPU) | reward | identified | QA cost | "
          "kb T^D s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    ready: dict[int, float] = {}
    for size in sizes:
        n = size[0] * size[1] * size[2]
        label = f"{n} ({size[0]}x{size[1]}x{size[2]})"
        for kind in ("flat", "scaled"):
            gb = flat_transition_bytes(n, sum(size)) / 1e9
            if kind == "flat" and gb > FLAT_LIMIT_GB:
                print(f"| {label} | flat | skipped: its [A, S, S] transition array alone is "
                      f"{gb:,.0f} GB | | | | | | | | | | | |")
                continue
            r = _run_child(kind, size, dialogs, seed)
            if isinstance(r, str):
                print(f"| {label} | {kind} | {r} | | | | | | | | | | | |")
                continue
            s = r["steps"]
            if kind == "scaled":
                ready[n] = r["ready"]
            print(f"| {label} | {kind} | {s['load']:.2f} | {s['prior']:.2f} | {s['td']:.2f} | "
                  f"{s['model']:.3f} | {s['solve']:.2f} | {r['ready']:.2f} | "
                  f"{r['peak_mb']:.0f} ({r['base_mb']:.0f}) | {r['turn_ms']:.3f} "
                  f"({r['turn_cpu_ms']:.3f}) | "
                  f"{r['reward']:.2f} | {r['identified']:.3f} | {r['qa_cost']:.2f} | "
                  + (f"{s['kb_td']:.2f} |" if "kb_td" in s else " |"), flush=True)
    if 750 in ready and 7500 in ready:
        print(f"\nscaled ready time 7,500 / 750 requests: {ready[7500] / ready[750]:.2f} "
              "(10 = linear)")


def office(seed: int, dialogs: int = 5000) -> None:
    """Flat vs scaled on the paper's 30-request office (module docstring)."""
    from assistant.dialog import scaled
    from assistant.dialog.policy import compute_policy, sample_requests
    from assistant.dialog.pomdp import build_model
    from assistant.dialog.scaled_model import of_model
    from experiments import dialog_world as dw
    from experiments.simulate import run_dialogs
    from experiments.table1 import SIM_PARAMS
    from reasoning.kb import KnowledgeBase
    from sim_world.office_map import load_map

    paper = load_map(dw.PAPER_ROUTES_MAP)
    kb = KnowledgeBase.load(paper)
    reqs = kb.requests()
    print(f"\nthe paper's office (30 requests, SIM_PARAMS, true model), {dialogs} dialogs, "
          f"seed {seed}")
    print("| br | manager | solve s | reward | scaled/flat | identified | QA cost | "
          "questions: hardest room (T^D) | easiest room (T^D) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for br, penalty in ((0.3, True), (0.7, True), (0.3, False)):
        know = dw.from_simulator(paper, br)
        td = know.delivery_success(reqs)
        extra = know.serve_extra(reqs) if penalty else know.serve_navigation_reward(reqs)
        model = build_model(reqs, kb.request_prior(), td, SIM_PARAMS, vocabulary=kb.vocabulary,
                            serve_extra=extra)
        rooms = model.value_index[:, 1]
        diag = np.array([td[rooms == k][:, rooms == k].diagonal()[0] for k in range(5)])
        hard, easy = int(np.argmin(diag)), int(np.argmax(diag))
        truth = sample_requests(model, dialogs, np.random.default_rng([seed, 1]))
        flat_reward = None
        for name in ("flat", "scaled"):
            t = time.perf_counter()
            policy: Any = (compute_policy(model, np.random.default_rng(seed)) if name == "flat"
                           else scaled.solve(model, of_model(model), np.random.default_rng(seed)))
            solve_s = time.perf_counter() - t
            b = run_dialogs(policy, truth, np.random.default_rng([seed, 2]))
            reward = float((-b.qa_cost + model.reward[model.serve_index(0) + b.served,
                                                      b.truth]).mean())
            flat_reward = reward if name == "flat" else flat_reward
            ratio = reward / flat_reward if flat_reward else float("nan")
            q = [float(b.questions[rooms[b.truth] == k].mean()) for k in (hard, easy)]
            label = f"{br}" if penalty else f"{br}, no wrong-serve penalty"
            print(f"| {label} | {name} | {solve_s:.2f} | {reward:.2f} | {ratio:.3f} | "
                  f"{b.correct.mean():.3f} | {b.qa_cost.mean():.2f} | "
                  f"{q[0]:.2f} (room{hard + 1}, {diag[hard]:.3f}) | "
                  f"{q[1]:.2f} (room{easy + 1}, {diag[easy]:.3f}) |", flush=True)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--child", nargs=4, metavar=("KIND", "I", "R", "P"))
    ap.add_argument("--dialogs", type=int, default=2000,
                    help="simulated dialogs per size (default: %(default)s)")
    ap.add_argument("--sizes", default=",".join("x".join(map(str, s)) for s in SIZES))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-office", action="store_true", help="skip the paper-office comparison")
    ap.add_argument("--office-only", action="store_true", help="only the paper-office comparison")
    ap.add_argument("--scale", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        kind, *dims = args.child
        child(kind, *map(int, dims), args.dialogs, args.seed)
        return
    sizes = tuple(tuple(int(x) for x in s.split("x")) for s in args.sizes.split(","))
    if not args.office_only:
        growth(sizes, args.dialogs, args.seed)  # type: ignore[arg-type]
    if not args.no_office:
        office(args.seed)


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).parent))
    main()

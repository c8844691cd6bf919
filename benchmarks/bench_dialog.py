"""Dialog POMDP: our finite-horizon PBVI policy vs pomdp-py (POUCT; exact value iteration).

Same POMDP for both (30 requests + success/failure, 43 actions, 13 observations; the table1
robot's model at br=0.3 on the paper-routes map), same simulated dialogs (true request, opening
sentence and person seed per dialog), the same 20-question truncation (forced serve of the most
likely request). Reports average reward, decision time per turn and time to (re)compute.

Then the runtime's own re-solve after a knowledge update, as `run` does it: the default office
and knowledge base after its first practice (300 R-Max episodes in a fresh state directory),
`assistant.runtime.wiring.runtime_policy` (a point at every partial opening), for the speech
channel and the typed one (`--no-runtime` skips it). Every solve here
runs on one BLAS thread (set below) unless OPENBLAS_NUM_THREADS says otherwise; the runtime
itself runs with numpy's default (one thread per core).

    .venv/bin/python benchmarks/bench_dialog.py [--dialogs 20] [--pouct-time 0.25] [--no-runtime]
    .venv/bin/python benchmarks/bench_dialog.py --runtime-only   # the re-solves, warm vs cold
    .venv/bin/python benchmarks/bench_dialog.py --scale   # flat vs scaled, 30 to 7,500 requests
    OPENBLAS_NUM_THREADS=2 .venv/bin/python benchmarks/bench_dialog.py --dialogs 1 --vi-dialogs 0
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # small matrices: threads only contend

import random
import sys
import time

import numpy as np
import pomdp_py

from assistant.dialog.belief import update
from assistant.dialog.policy import (
    DialogPolicy,
    compute_policy,
    opening_likelihood,
    opening_observations,
)
from assistant.dialog.pomdp import ActionKind, DialogModel, build_model
from experiments import dialog_world as dw
from experiments.person import PersonChannel
from experiments.table1 import SIM_PARAMS
from reasoning.kb import KnowledgeBase
from sim_world.office_map import load_map


def the_model() -> DialogModel:
    office = load_map(dw.PAPER_ROUTES_MAP)
    kb = KnowledgeBase.load(office)
    know = dw.from_simulator(office, 0.3)
    reqs = kb.requests()
    return build_model(reqs, kb.request_prior(), know.delivery_success(reqs), SIM_PARAMS,
                       vocabulary=kb.vocabulary, serve_extra=know.serve_navigation_reward(reqs))


# -- the same POMDP in pomdp-py's terms ------------------------------------------------------


class S(pomdp_py.State):
    def __init__(self, i: int) -> None:
        self.i = i

    def __hash__(self) -> int:
        return self.i

    def __eq__(self, other: object) -> bool:
        return isinstance(other, S) and other.i == self.i


class A(pomdp_py.Action):
    def __init__(self, i: int) -> None:
        self.i = i

    def __hash__(self) -> int:
        return self.i

    def __eq__(self, other: object) -> bool:
        return isinstance(other, A) and other.i == self.i


class O(pomdp_py.Observation):  # noqa: E742
    def __init__(self, i: int) -> None:
        self.i = i

    def __hash__(self) -> int:
        return self.i

    def __eq__(self, other: object) -> bool:
        return isinstance(other, O) and other.i == self.i


class Trans(pomdp_py.TransitionModel):
    def __init__(self, t: np.ndarray) -> None:
        self.t = t
        self.states = [S(i) for i in range(t.shape[1])]

    def probability(self, next_state, state, action):  # type: ignore[no-untyped-def]
        return float(self.t[action.i, state.i, next_state.i])

    def sample(self, state, action):  # type: ignore[no-untyped-def]
        row = self.t[action.i, state.i]
        return self.states[random.choices(range(len(row)), weights=row)[0]]

    def get_all_states(self):  # type: ignore[no-untyped-def]
        return self.states


class Obs(pomdp_py.ObservationModel):
    def __init__(self, o: np.ndarray) -> None:
        self.o = o
        self.obs = [O(i) for i in range(o.shape[2])]

    def probability(self, observation, next_state, action):  # type: ignore[no-untyped-def]
        return float(self.o[action.i, next_state.i, observation.i])

    def sample(self, next_state, action):  # type: ignore[no-untyped-def]
        row = self.o[action.i, next_state.i]
        return self.obs[random.choices(range(len(row)), weights=row)[0]]

    def get_all_observations(self):  # type: ignore[no-untyped-def]
        return self.obs


class Rew(pomdp_py.RewardModel):
    def __init__(self, r: np.ndarray) -> None:
        self.r = r

    def sample(self, state, action, next_state):  # type: ignore[no-untyped-def]
        return float(self.r[action.i, state.i])


class Pol(pomdp_py.RolloutPolicy):
    def __init__(self, n_actions: int) -> None:
        self.actions = [A(i) for i in range(n_actions)]

    def sample(self, state):  # type: ignore[no-untyped-def]
        return random.choice(self.actions)

    def rollout(self, state, history=None):  # type: ignore[no-untyped-def]
        return random.choice(self.actions)

    def get_all_actions(self, state=None, history=None):  # type: ignore[no-untyped-def]
        return self.actions


def agent_for(model: DialogModel, belief: np.ndarray) -> pomdp_py.Agent:
    p = model.pomdp
    full = np.concatenate([belief, [0.0, 0.0]])
    hist = pomdp_py.Histogram({S(i): float(full[i]) for i in range(len(full))})
    return pomdp_py.Agent(hist, Pol(p.transition.shape[0]), Trans(p.transition),
                          Obs(p.observation), Rew(p.reward))


# -- running dialogs -------------------------------------------------------------------------


def run_dialog(model: DialogModel, choose, truth: int, b0: np.ndarray, seed: int,  # type: ignore[no-untyped-def]
               on_obs=None) -> tuple[float, list[float]]:
    """One dialog from belief b0; returns (reward, decision times)."""
    channel = PersonChannel.of(model)
    rng = np.random.default_rng(seed)
    b, cost, times = b0.copy(), 0.0, []
    for asked in range(model.max_turns + 1):
        t0 = time.perf_counter()
        forced = asked >= model.max_turns
        a = model.serve_index(int(np.argmax(b))) if forced else choose(b, asked)
        times.append(time.perf_counter() - t0)
        spec = model.actions[a]
        if spec.kind is ActionKind.SERVE:
            return -cost + float(model.reward[a, truth]), times
        o = int(channel.sample(np.array([truth]), np.array([a]), rng)[0])
        cost -= float(model.reward[a, truth])
        b = update(b, a, o, model)
        if on_obs is not None:
            on_obs(a, o, b)
    raise AssertionError("unreachable")


def main() -> None:
    if "--scale" in sys.argv[1:]:  # the growth curve, 30 to 7,500 requests (issue 16)
        import bench_dialog_scale

        bench_dialog_scale.main([a for a in sys.argv[1:] if a != "--scale"])
        return
    ap = argparse.ArgumentParser()
    ap.add_argument("--dialogs", type=int, default=20)
    ap.add_argument("--pouct-time", type=float, default=0.25, help="POUCT seconds per turn")
    ap.add_argument("--ours-dialogs", type=int, default=5000)
    ap.add_argument("--vi-dialogs", type=int, default=3, help="dialogs for pomdp-py's VI")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-runtime", action="store_true",
                    help="skip timing the runtime's re-solve on the default knowledge base")
    ap.add_argument("--runtime-only", action="store_true",
                    help="only the runtime's re-solves (cold, then warm vs cold after an update)")
    ap.add_argument("--update", action="append", type=_update, metavar="BR:EPISODES",
                    help="a knowledge update re-solved warm and cold: every blocking area's "
                         "rate becomes BR and one learning session of EPISODES meets it "
                         "(repeatable; default "
                         + " and ".join(f"{b:g}:{e}" for b, e in DEFAULT_UPDATES) + ")")
    args = ap.parse_args()
    updates = tuple(args.update or DEFAULT_UPDATES)
    if args.runtime_only:
        runtime_resolve(args.seed, updates)
        return
    random.seed(args.seed)
    model = the_model()
    print(f"POMDP: {model.n} requests + 2 terminal states, {len(model.actions)} actions, "
          f"{len(model.observations)} observations, horizon {model.max_turns} questions")

    t0 = time.process_time()
    w0 = time.perf_counter()
    policy = compute_policy(model, np.random.default_rng(args.seed))
    solve_cpu, solve_wall = time.process_time() - t0, time.perf_counter() - w0
    print(f"ours: finite-horizon PBVI, {policy.result.n_points} beliefs, "
          f"{sum(len(s.alphas) for s in policy.plan.stages)} alpha vectors; "
          f"(re)solve {solve_cpu:.2f} s CPU ({solve_wall:.2f} s wall); "
          f"est. bound {policy.result.bound:.1f} (eps_B {policy.result.density:.3f})")

    rng = np.random.default_rng([args.seed, 1])
    n = max(args.dialogs, args.ours_dialogs)
    truth = rng.choice(model.n, size=n, p=model.prior)
    heard = opening_observations(model.obs_prob, model, truth, rng)
    b0 = model.prior[None, :] * opening_likelihood(model, heard)
    b0 /= b0.sum(axis=1, keepdims=True)

    def ours(b: np.ndarray, asked: int) -> int:
        return policy.act(b, asked)[0]

    results: dict[str, tuple[list[float], list[float]]] = {}
    rewards, times = [], []
    for i in range(n):
        r, t = run_dialog(model, ours, int(truth[i]), b0[i], seed=1000 + i)
        rewards.append(r)
        times += t
    results["ours (all)"] = (rewards, times)
    results["ours (same dialogs)"] = (rewards[: args.dialogs], times)

    # pomdp-py POUCT on the same dialogs (histogram belief, exact Bayes update like ours)
    pouct_r, pouct_t = [], []
    for i in range(args.dialogs):
        agent = agent_for(model, b0[i])
        planner = pomdp_py.POUCT(max_depth=model.max_turns, discount_factor=model.gamma,
                                 planning_time=args.pouct_time, exploration_const=160,
                                 rollout_policy=agent.policy_model)

        def choose(b: np.ndarray, asked: int, agent=agent, planner=planner) -> int:  # type: ignore[no-untyped-def]
            return int(planner.plan(agent).i)

        def on_obs(a: int, o: int, b: np.ndarray, agent=agent, planner=planner) -> None:  # type: ignore[no-untyped-def]
            agent.update_history(A(a), O(o))
            planner.update(agent, A(a), O(o))
            full = np.concatenate([b, [0.0, 0.0]])
            agent.set_belief(pomdp_py.Histogram({S(k): float(full[k])
                                                 for k in range(len(full))}))

        r, t = run_dialog(model, choose, int(truth[i]), b0[i], seed=1000 + i, on_obs=on_obs)
        pouct_r.append(r)
        pouct_t += t
    results[f"pomdp-py POUCT ({args.pouct_time:g} s/turn)"] = (pouct_r, pouct_t)

    # pomdp-py exact value iteration: enumerates policy trees; horizon 1 only is feasible
    vi_note = ""
    try:
        agent = agent_for(model, b0[0])
        t0 = time.perf_counter()
        vi = pomdp_py.ValueIteration(horizon=1, discount_factor=model.gamma)
        vi.plan(agent)
        vi_time = time.perf_counter() - t0
        vi_r, vi_t = [], []
        for i in range(min(args.vi_dialogs, args.dialogs)):
            agent = agent_for(model, b0[i])

            def choose_vi(b: np.ndarray, asked: int, agent=agent) -> int:  # type: ignore[no-untyped-def]
                full = np.concatenate([b, [0.0, 0.0]])
                agent.set_belief(pomdp_py.Histogram({S(k): float(full[k])
                                                     for k in range(len(full))}))
                return int(vi.plan(agent).i)

            r, t = run_dialog(model, choose_vi, int(truth[i]), b0[i], seed=1000 + i)
            vi_r.append(r)
            vi_t += t
        results["pomdp-py ValueIteration (horizon 1)"] = (vi_r, vi_t)
        vi_note = (f"pomdp-py ValueIteration horizon 1 plans in {vi_time:.2f} s per call; "
                   f"horizon 2 would enumerate 43 x 43^13 policy trees (not attempted).")
    except Exception as exc:
        vi_note = f"pomdp-py ValueIteration failed: {type(exc).__name__}: {exc}"

    print()
    print("| policy | dialogs | reward (mean ± se) | decision ms/turn | ratio vs ours |")
    print("|---|---|---|---|---|")
    ours_ms = 1e3 * float(np.mean(results["ours (all)"][1]))
    for name, (r, t) in results.items():
        r_arr = np.array(r)
        ms = 1e3 * float(np.mean(t))
        print(f"| {name} | {len(r)} | {r_arr.mean():.2f} ± {r_arr.std() / np.sqrt(len(r)):.2f} "
              f"| {ms:.3f} | {ms / ours_ms:.0f}x |")
    print()
    print(f"(re)compute: ours {solve_cpu:.2f} s CPU; POUCT has no offline policy (it plans "
          f"online every turn); {vi_note}")
    diff = np.array(results["ours (same dialogs)"][0]) - np.array(pouct_r)
    print(f"paired reward difference ours - POUCT on the same {len(diff)} dialogs: "
          f"{diff.mean():.2f} ± {diff.std() / np.sqrt(len(diff)):.2f}")
    if not args.no_runtime:
        runtime_resolve(args.seed, updates)


DEFAULT_UPDATES = ((0.5, 60), (0.7, 200))
"""The knowledge updates the warm re-solve is checked on: a small one (T^D moves by about
0.05 with seed 0; with seeds 1-4 it moves nothing, and warm equals cold) and a larger one
(about 0.2)."""


def _update(text: str) -> tuple[float, int]:
    """`--update BR:EPISODES`."""
    try:
        br, episodes = text.split(":")
        value = (float(br), int(episodes))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not BR:EPISODES (such as 0.7:200)") from None
    if not 0.0 <= value[0] <= 1.0 or value[1] < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: BR is in [0, 1], EPISODES at least 1")
    return value


def runtime_resolve(seed: int, updates: tuple[tuple[float, int], ...] = DEFAULT_UPDATES,
                    practice: int = 300) -> None:
    """Time the runtime's dialog re-solve after its first practice (module docstring), then
    each knowledge update in `updates` from a copy of that practised state."""
    import shutil
    import tempfile
    from pathlib import Path

    from assistant.dialog.pomdp import TYPED, ObservationParams
    from assistant.runtime.wiring import runtime_policy
    from reasoning.learning import IdleLearner, LearnConfig
    from sim_world.office_map import load_map

    office = load_map(None)
    with tempfile.TemporaryDirectory(prefix="krr-bench-dialog-") as tmp:
        practised = Path(tmp) / "practised"
        kb = KnowledgeBase.load(office, [], practised)
        IdleLearner(kb, np.random.default_rng(seed), LearnConfig(episodes=practice)).run(None)
        print()
        print(f"runtime re-solve (default office, knowledge base v{kb.version} after {practice} "
              "practice episodes, partial openings):")
        solved = {}
        for name, params in (("speech", ObservationParams()), ("typed", TYPED)):
            t0, w0 = time.process_time(), time.perf_counter()
            solved[name] = pol = runtime_policy(kb, office, params, seed)
            cpu, wall = time.process_time() - t0, time.perf_counter() - w0
            print(f"  {name:<6} channel: {wall:.2f} s wall, {cpu:.2f} s CPU, "
                  f"{pol.result.n_points} beliefs (target < 2 s on 2 cores)")
        for i, (br, more) in enumerate(updates):
            copy = Path(tmp) / f"update-{i}"
            shutil.copytree(practised, copy)
            warm_resolve(KnowledgeBase.load(office, [], copy), office, seed, more, br,
                         solved["speech"])  # type: ignore[arg-type]


def warm_resolve(kb: KnowledgeBase, office: object, seed: int, more: int, br: float,
                 before: DialogPolicy) -> None:
    """A knowledge update, re-solved warm and cold, on the speech channel.

    `before` is the runtime's speech-channel policy of `kb` before the update (a cold solve
    that kept its plans, `wiring.runtime_policy`).

    The update is what re-solves the runtime's policy once its knowledge has converged: the
    world changed (every blocking area's rate from the map's 0.3 to `br`) and one idle-learning
    session of `more` episodes met it (the drift rule refreshes the changed pairs). Further
    sessions in an unchanged world after the first practice change T^D by nothing, so they
    would test no re-solve at all.

    Times the solver alone (the dialog model, plingo's T^D, is built once and timed apart),
    and the value gap warm - cold on a fixed probe set: 300 beliefs reachable from the prior
    and the partial openings along the cold policy (seed 7), as a share of the cold values'
    range, both ways and where the warm one falls below; beside it the gap between two cold
    solves with different seeds, the solver's own spread.
    """
    from assistant.dialog.policy import (
        _policy_explorer,
        partial_opening_beliefs,
        sample_beliefs,
        warm_policy,
    )
    from assistant.dialog.pomdp import ObservationParams
    from assistant.runtime.wiring import dialog_model
    from reasoning.learning import IdleLearner, LearnConfig
    from sim_world.grid_sim import GridSimulator

    params = ObservationParams()
    config = LearnConfig(episodes=more)
    world = office.with_blocking_rate(br)  # type: ignore[attr-defined]

    def changed(condition, rng, horizon):  # type: ignore[no-untyped-def]
        return GridSimulator(world, condition, rng, max_steps=horizon,
                             step_cost=config.rmax.step_cost, rmax=config.rmax.rmax)

    IdleLearner(kb, np.random.default_rng(seed + 1), config, env_factory=changed).run(None)
    w0 = time.perf_counter()
    model = dialog_model(kb, office, params)  # type: ignore[arg-type]
    build = time.perf_counter() - w0
    w0, c0 = time.perf_counter(), time.process_time()
    warm = warm_policy(model, before)
    warm_s, warm_cpu = time.perf_counter() - w0, time.process_time() - c0
    w0, c0 = time.perf_counter(), time.process_time()
    cold = compute_policy(model, np.random.default_rng(seed), partial_openings=True)
    cold_s, cold_cpu = time.perf_counter() - w0, time.process_time() - c0
    other = compute_policy(model, np.random.default_rng(seed + 1), partial_openings=True)
    start = np.vstack([model.prior[None, :], partial_opening_beliefs(model)])
    probe = sample_beliefs(model.pomdp, start, 300, np.random.default_rng(7), depth=20,
                           explore=_policy_explorer(model, cold.plan.stages[-1]))
    vc = np.array([cold.value(b) for b in probe])
    span = float(vc.max() - vc.min())

    def gap(pol: object) -> str:
        v = np.array([pol.value(b) for b in probe])  # type: ignore[attr-defined]
        d, below = np.abs(v - vc), np.maximum(vc - v, 0.0)
        return (f"max {100 * d.max() / span:.2f} %, mean {100 * d.mean() / span:.2f} % "
                f"(below the cold one: max {100 * below.max() / span:.2f} %, mean "
                f"{100 * below.mean() / span:.2f} %)")

    was = ", ".join(sorted({f"{a.blocking_rate:g}" for a in office.blocking_areas}))  # type: ignore[attr-defined]
    print(f"  knowledge update (br {was} -> {br:g}, +{more} episodes, T^D moved by at most "
          f"{np.abs(model.td - before.model.td).max():.3f}); model built in {build:.2f} s:")
    print(f"  warm re-solve {warm_s:.2f} s wall ({warm_cpu:.2f} s CPU), cold re-solve "
          f"{cold_s:.2f} s wall ({cold_cpu:.2f} s CPU), x{cold_cpu / warm_cpu:.1f} in CPU; "
          f"value gap warm vs cold on {len(probe)} probe beliefs "
          f"{gap(warm)} of the value range {span:.1f} (target < 1 %, warm < 0.5 s); "
          f"two cold solves, seeds {seed} and {seed + 1}: {gap(other)}")


if __name__ == "__main__":
    main()

"""`bench table2`: the entropy of the beliefs at which the KRR-RL robot chooses to deliver.

As in the paper: draw random beliefs over all requests, ask the policy (learned under each br)
what to do, and keep the entropy of those at which it serves, grouped by the served room.

Random beliefs lie far from the beliefs a dialog reaches, where the point-based policy is only
extrapolated, so the policy of this experiment is solved with `SOLVER_POINTS` extra random
beliefs of the same distribution (drawn with another seed than the evaluated ones) in its point
set. Without them the policy's choices at random beliefs are noise (a flat belief may be served
to whichever room is easiest), not the policy's judgement.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from assistant.dialog.belief import entropy_batch
from experiments import dialog_world as dw
from experiments.common import BenchContext, BenchResult, progress
from experiments.table1 import BLOCKING_RATES, knowledge_for, robot_for

NAME = "table2"
SUMMARY = "entropy of the belief when delivery is chosen, per room and blocking rate"
DEFAULT_TRIALS = 100_000
"""Random beliefs evaluated per br. The policy serves a given room at only 1-1.7 % of them, so at
20,000 each mean rested on 150-330 beliefs (standard error about .009, as large as some of the
differences between blocking rates); 100,000 costs little more, since the solve dominates."""
ROOMS: tuple[str, ...] = ("room1", "room2", "room5")
SOLVER_POINTS = 2000
"""Random beliefs added to the solver's point set (see the module docstring)."""

PAPER: list[dict[str, Any]] = [
    {"br": br, "room": room, "entropy_mean": m, "entropy_std": s, "entropy_max": x}
    for br, vals in (
        (0.1, ((.274, .090, .419), (.221, .075, .334), (.177, .063, .269))),
        (0.5, ((.154, .056, .233), (.111, .044, .176), (.100, .041, .156))),
        (0.7, ((.132, .050, .207), (.104, .042, .166), (.100, .041, .156))),
    )
    for room, (m, s, x) in zip(ROOMS, vals, strict=True)
]


def random_beliefs(n_states: int, m: int, rng: np.random.Generator) -> np.ndarray:
    """`m` random beliefs: Dirichlet with a concentration drawn log-uniformly in [0.01, 1].

    Small concentrations give peaked beliefs (where serving can be right), large ones flat
    beliefs, so the draws cover every entropy from 0 to log2(n).
    """
    alpha = np.exp(rng.uniform(np.log(0.01), 0.0, size=(m, 1)))
    g = rng.gamma(np.broadcast_to(alpha, (m, n_states)))
    g += 1e-300
    return np.asarray(g / g.sum(axis=1, keepdims=True))


def run(ctx: BenchContext) -> BenchResult:
    """Run the experiment (`trials` random beliefs per blocking rate)."""
    seed = ctx.settings.seed
    rows: list[dict[str, Any]] = []
    sources = set()
    n = len(dw.kb_of(ctx).requests())
    for k, br in enumerate(progress(ctx, BLOCKING_RATES, "table2 br", len(BLOCKING_RATES))):
        points = random_beliefs(n, SOLVER_POINTS, np.random.default_rng([seed, 50 + k]))
        robot = robot_for(ctx, knowledge_for(ctx, br), np.random.default_rng([seed, 10 + k]),
                          extra_points=points)
        sources.add(robot.knowledge.source)
        model = robot.policy.model
        beliefs = random_beliefs(model.n, ctx.trials, np.random.default_rng([seed, 40 + k]))
        acts, _ = robot.policy.act_batch(beliefs, np.zeros(len(beliefs), dtype=np.int64))
        serve0 = model.serve_index(0)
        serving = acts >= serve0
        rooms = np.array([r[1] for r in model.requests])[np.maximum(acts - serve0, 0)]
        ent = entropy_batch(beliefs)
        for room in ROOMS:
            sel = serving & (rooms == room)
            e = ent[sel]
            rows.append({"br": br, "room": room,
                         "entropy_mean": float(e.mean()) if e.size else float("nan"),
                         "entropy_std": float(e.std()) if e.size else float("nan"),
                         "entropy_max": float(e.max()) if e.size else float("nan"),
                         "n": int(e.size)})
    notes = [
        "Entropy in bits of the joint belief over the 30 requests at which the policy (all 20 "
        "questions still allowed) chooses serve(I,R,P), grouped by the served room R. Random "
        "beliefs: Dirichlet with a concentration drawn log-uniformly in [0.01, 1] (the paper "
        "does not say how its random beliefs were drawn, nor the log base); n = beliefs of "
        "that group. The claim to reproduce is the direction: higher br → lower entropy, and "
        "room5 (the hardest delivery) needs the lowest entropy.",
        f"The policy is solved with {SOLVER_POINTS} further random beliefs of the same "
        "distribution (another seed) in its point set: point-based values are exact only at "
        "their points, and random beliefs lie far from those a dialog reaches.",
        "Navigation knowledge: " + "; ".join(sorted(sources)) + ".",
    ]
    return BenchResult(rows=rows, paper=PAPER,
                       columns=("br", "room", "entropy_mean", "entropy_std", "entropy_max", "n"),
                       notes=notes, extra={"map": str(dw.office_of(ctx).name)})

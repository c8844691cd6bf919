"""`bench trial`: one illustrative dialog, turn by turn, with the belief per slot (Figure 6)."""

from __future__ import annotations

from typing import Any

import numpy as np

from assistant.bars import bar
from assistant.dialog.belief import marginals
from assistant.dialog.manager import DialogManager
from assistant.dialog.pomdp import ObservationParams
from experiments.common import BenchContext, BenchResult, pyplot, save_figure
from experiments.person import SimulatedPerson
from experiments.table1 import STATIC_BR, knowledge_for, robot_for
from speech.protocols import SLOTS

NAME = "trial"
SUMMARY = "one illustrative trial: the robot's questions and the belief bars per slot"
DEFAULT_TRIALS = 1
REQUEST = ("coke", "room2", "bob")
"""The paper's demo request: a coke for Bob to office 2."""
TRIAL_PARAMS = ObservationParams(value_accuracy=0.8, value_unknown=0.05, confirm_accuracy=0.9,
                                 confirm_unknown=0.05)
"""A better recogniser than table1's (the paper's demo ran on a real robot with SAPI)."""


def _bars(marg: dict[str, float], width: int = 24) -> str:
    return "  ".join(f"{v} {bar(p, width)} {p:.2f}" for v, p in marg.items())


def run(ctx: BenchContext) -> BenchResult:
    """Run one dialog for `REQUEST` with the robot learned at br = 0.3 (seeded)."""
    seed = ctx.settings.seed
    robot = robot_for(ctx, knowledge_for(ctx, STATIC_BR), np.random.default_rng([seed, 3]),
                      TRIAL_PARAMS)
    model = robot.policy.model
    person = SimulatedPerson(REQUEST, model, np.random.default_rng([seed, 70]))
    dm = DialogManager(robot.policy, name_likelier=False)
    action = dm.start()
    beliefs = [marginals(dm.belief, model)]
    rows: list[dict[str, Any]] = []
    p = TRIAL_PARAMS
    lines = [f"true request <{', '.join(REQUEST)}>; robot learned at br={STATIC_BR:g}; "
             f"recognition: values {p.value_accuracy:.0%} right, yes/no "
             f"{p.confirm_accuracy:.0%} right", "",
             _belief_text("turn 0 (prior)", beliefs[0])]
    while not action.is_serve:
        assert action.expectation is not None
        obs = person.answer(action.expectation)
        heard = obs.kind.value + (f" {dict(obs.slots)}" if obs.slots else "")
        action_text = action.text
        action = dm.step(obs)
        s = dm.summary()
        beliefs.append({k: dict(v) for k, v in s.marginals.items()})
        rows.append({"turn": s.turn, "robot": action_text, "heard": heard,
                     "next": action.text, "entropy": s.entropy,
                     **{slot: max(s.marginals[slot].items(), key=lambda kv: kv[1])[0]
                        for slot in SLOTS}})
        lines += [f"robot: {action_text}", f"heard: {heard}",
                  _belief_text(f"turn {s.turn}", beliefs[-1])]
    lines.append(f"robot: {action.text}  ({dm.questions} questions, QA cost {dm.qa_cost:.1f})")
    plot = _plot(ctx, beliefs, model.values)
    return BenchResult(rows=rows, columns=("turn", "robot", "heard", "item", "room", "person",
                                           "entropy", "next"),
                       notes=["```\n" + "\n".join(lines) + "\n```"], plots=[plot],
                       extra={"beliefs": beliefs, "served": list(action.request or ())})


def _belief_text(title: str, marg: dict[str, dict[str, float]]) -> str:
    return "\n".join([title] + [f"  {slot:<6} {_bars(marg[slot])}" for slot in SLOTS])


def _plot(ctx: BenchContext, beliefs: list[dict[str, dict[str, float]]],
          values: tuple[tuple[str, ...], ...]) -> Any:
    plt = pyplot()

    order = ("item", "person", "room")  # the paper's left-to-right order per turn
    fig, ax = plt.subplots(figsize=(2.2 + 1.6 * len(beliefs), 4.2))
    cmap = plt.get_cmap("tab10")
    for t, marg in enumerate(beliefs):
        for j, slot in enumerate(order):
            x = t * (len(order) + 1) + j
            bottom = 0.0
            for k, v in enumerate(values[SLOTS.index(slot)]):
                p = marg[slot][v]
                ax.bar(x, p, bottom=bottom, color=cmap(k), edgecolor="white", width=0.9)
                if p > 0.12:
                    ax.text(x, bottom + p / 2, v, ha="center", va="center", fontsize=6)
                bottom += p
    ax.set_xticks([t * (len(order) + 1) + 1 for t in range(len(beliefs))])
    ax.set_xticklabels([f"turn {t}" for t in range(len(beliefs))])
    ax.set_ylabel("belief (bars: item, person, room)")
    ax.set_ylim(0, 1)
    fig.tight_layout()
    return save_figure(ctx, fig, "trial.png")

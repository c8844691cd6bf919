"""Many simulated dialogs at once (vectorised): the policy against simulated people."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from assistant.dialog.belief import entropy_batch, update_batch
from assistant.dialog.policy import DialogPolicy, opening_likelihood, opening_observations
from assistant.dialog.pomdp import ActionKind, DialogModel
from assistant.dialog.scaled import ScaledPolicy
from experiments.person import PersonChannel

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

ExperimentPolicy = DialogPolicy | ScaledPolicy[DialogModel]
"""A policy the experiments run: the flat POMDP's (the default) or the summary-space manager's
(``--dialog scaled``), both on the flat model whose arrays simulate the people."""


@dataclass(frozen=True, slots=True)
class DialogBatch:
    """Outcomes of m simulated dialogs (one entry per dialog)."""

    truth: IntArray
    served: IntArray
    """Index of the served request."""
    qa_cost: FloatArray
    """Sum of question costs (the opening request is free)."""
    questions: IntArray
    truncated: npt.NDArray[np.bool_]
    """Forced to serve after max_turns questions."""
    entropy: FloatArray
    """Entropy (bits) of the belief at the moment of serving."""

    @property
    def correct(self) -> npt.NDArray[np.bool_]:
        """The served request is the true one."""
        return np.asarray(self.served == self.truth, dtype=np.bool_)


def run_dialogs(
    policy: ExperimentPolicy,
    truth: IntArray,
    rng: np.random.Generator,
    channel: PersonChannel | None = None,
    *,
    opening: bool = True,
) -> DialogBatch:
    """Run one dialog per true request in `truth`, all in lock step.

    Args:
        policy: The robot's policy (its model is the robot's belief model).
        truth: [m] true request indices.
        rng: Source of every draw.
        channel: The simulated people's channel (default: the robot model's own).
        opening: Start with the opening request sentence (as the real dialog does).

    Returns:
        The batch's outcomes.
    """
    model = policy.model
    channel = channel or PersonChannel.of(model)
    m = truth.size
    b = np.broadcast_to(model.prior, (m, model.n)).copy()
    if opening:
        heard = opening_observations(channel.obs_prob, model, truth, rng)
        b = update_batch(b, opening_likelihood(model, heard))
    served = np.full(m, -1, dtype=np.int64)
    cost = np.zeros(m)
    asked = np.zeros(m, dtype=np.int64)
    trunc = np.zeros(m, dtype=bool)
    ent = np.zeros(m)
    active = np.ones(m, dtype=bool)
    serve0 = model.serve_index(0)
    q_cost = np.array([model.ask_cost if s.kind is ActionKind.ASK else model.confirm_cost
                       if s.kind is ActionKind.CONFIRM else 0.0 for s in model.actions])
    while active.any():
        rows = np.flatnonzero(active)
        acts, forced = policy.act_batch(b[rows], asked[rows])
        serving = acts >= serve0
        done = rows[serving]
        served[done] = acts[serving] - serve0
        trunc[done] = forced[serving]
        ent[done] = entropy_batch(b[done])
        active[done] = False
        rows, acts = rows[~serving], acts[~serving]
        if rows.size == 0:
            break
        obs = channel.sample(truth[rows], acts, rng)
        b[rows] = update_batch(b[rows], model.obs_prob[acts, :, obs])
        cost[rows] += q_cost[acts]
        asked[rows] += 1
    return DialogBatch(truth, served, cost, asked, trunc, ent)


"""The dialog belief: the Bayes update as a pure function, and summaries for the bus and monitor."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from assistant.dialog.pomdp import ActionKind, DialogModel
from assistant.dialog.protocols import RequestSpace
from speech.protocols import SLOTS, Observation, ObservationKind

FloatArray = npt.NDArray[np.float64]

#: Action index meaning "the opening request" (not a POMDP action of the policy).
OPENING = -1


def likelihood(model: DialogModel, action: int, obs: Observation | int) -> FloatArray:
    """O(o | s, a) over the request states for one action and observation.

    `action` is a model action index or `OPENING`. `obs` is a model observation index or a
    speech `Observation`; for the latter, every slot value heard counts (through the general
    question channel of that slot), so a correction "no, coffee" after "Should I deliver a
    coke?" and a whole request sentence are both used, each at the accuracy of the
    observation's confidence bin where the channel has bins (`ObservationParams.accuracy_of`),
    so a low-confidence "coke" weighs less than a clear one. A slot not heard, and UNKNOWN,
    give a likelihood that is the same for every state.

    A general question answered with the whole request ("a coke for bob to office two" after
    "Which room should I deliver it to?") is heard as the opening would hear it: each slot not
    asked about, unprompted, at the accuracy of that slot in the opening request, which is the
    value channel's (`ObservationParams.accuracy_of`; a calibration measures it mostly on
    opening requests, `assistant.dialog.calibrated`). The policy is planned on one value per
    question, so such an answer only tells the belief more than the plan expected.
    """
    if isinstance(obs, int | np.integer):
        if action == OPENING:
            raise ValueError("the opening takes a speech Observation, not an index")
        return np.asarray(model.obs_prob[action, :, int(obs)], dtype=np.float64)
    if action != OPENING and model.actions[action].kind is ActionKind.SERVE:
        return np.ones(model.n)
    if obs.kind is ObservationKind.VALUES:
        lik = np.ones(model.n)
        heard = {s: v for s, v in obs.slots.items() if s in SLOTS}
        if action != OPENING and not heard:
            return np.asarray(model.obs_prob[action, :, model.unknown], dtype=np.float64)
        for slot, value in heard.items():
            lik = lik * model.slot_likelihood(slot, value, obs.confidence)
        return lik
    if action == OPENING:
        return np.ones(model.n)
    spec = model.actions[action]
    if spec.kind is ActionKind.CONFIRM and obs.kind in (ObservationKind.YES, ObservationKind.NO):
        return model.confirm_likelihood(action, obs.kind is ObservationKind.YES, obs.confidence)
    return np.asarray(model.obs_prob[action, :, model.unknown], dtype=np.float64)


def update(b: FloatArray, action: int, obs: Observation | int, model: DialogModel) -> FloatArray:
    """Bayes' rule for one turn: ``b'(s) = O(o | s, a) b(s) / sum_x O(o | x, a) b(x)``.

    Questions do not change the request (``T(s' | s, a) = 1[s' = s]``), so the prediction step
    of the general update ``b'(s') ∝ O(o | s', a) sum_s T(s' | s, a) b(s)`` is the identity.
    When the observation has probability 0 under `b` (it cannot happen under the model), the
    belief is returned unchanged rather than divided by zero.

    Args:
        b: [n] belief over the requests.
        action: Model action index, or `OPENING` for the opening request sentence.
        obs: Model observation index, or a speech `Observation`.
        model: The dialog model.

    Returns:
        The new belief (a new array; `b` is not modified).
    """
    post = likelihood(model, action, obs) * np.asarray(b, dtype=np.float64)
    total = post.sum()
    if not np.isfinite(total) or total <= 0.0:
        return np.array(b, dtype=np.float64, copy=True)
    return np.asarray(post / total, dtype=np.float64)


def update_batch(beliefs: FloatArray, lik: FloatArray) -> FloatArray:
    """The same update for many dialogs at once ([m, n] beliefs, [m, n] likelihoods)."""
    post = beliefs * lik
    total = post.sum(axis=1, keepdims=True)
    bad = ~(total > 0)
    out = np.divide(post, np.where(bad, 1.0, total))
    if bad.any():
        out[bad[:, 0]] = beliefs[bad[:, 0]]
    return out


def entropy(b: FloatArray) -> float:
    """Shannon entropy of a belief, in bits."""
    p = np.asarray(b, dtype=np.float64)
    p = p[p > 0]
    return float(-(p * np.log2(p)).sum())


def entropy_batch(beliefs: FloatArray) -> FloatArray:
    """Entropy in bits of each row."""
    with np.errstate(divide="ignore", invalid="ignore"):
        logs = np.where(beliefs > 0, np.log2(np.where(beliefs > 0, beliefs, 1.0)), 0.0)
    return np.asarray(-(beliefs * logs).sum(axis=1), dtype=np.float64)


def marginals(b: FloatArray, model: RequestSpace) -> dict[str, dict[str, float]]:
    """The belief's marginal over each slot's values."""
    out: dict[str, dict[str, float]] = {}
    for k, slot in enumerate(SLOTS):
        vals = model.values[k]
        m = np.bincount(model.value_index[:, k], weights=b, minlength=len(vals))
        out[slot] = {v: float(p) for v, p in zip(vals, m, strict=True)}
    return out


@dataclass(frozen=True, slots=True)
class BeliefSummary:
    """What the bus's `belief` key and the monitor show after a turn."""

    turn: int
    marginals: Mapping[str, Mapping[str, float]]
    top: tuple[tuple[tuple[str, str, str], float], ...]
    """The most likely requests with their probabilities, best first."""
    entropy: float
    """Entropy of the joint belief, in bits."""

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready fields."""
        return {
            "turn": self.turn,
            "marginals": {s: dict(m) for s, m in self.marginals.items()},
            "top": [{"item": r[0], "room": r[1], "person": r[2], "p": p} for r, p in self.top],
            "entropy": self.entropy,
        }


def top_k(b: FloatArray, k: int) -> npt.NDArray[np.intp]:
    """Indices of the k largest entries, best first (ties: lower index first), O(n)."""
    if b.size <= k:
        return np.argsort(-b, kind="stable")
    part = np.argpartition(-b, k - 1)[:k]
    return part[np.lexsort((part, -b[part]))]


def summary(b: FloatArray, model: RequestSpace, turn: int = 0, k: int = 3) -> BeliefSummary:
    """Marginals per slot, the top-k requests and the entropy of belief `b`."""
    order = top_k(b, k)
    top = tuple((model.requests[i], float(b[i])) for i in order)
    return BeliefSummary(turn, marginals(b, model), top, entropy(b))

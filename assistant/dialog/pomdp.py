"""The dialog POMDP as plain arrays: states are requests, actions questions or serves.

States are the service requests `<item, room, person>` the knowledge base lists (30 in the default
office) plus the two terminal states success and failure. Actions, in this order:

* one general question per slot ("Which item is it?", cost `ask_cost`),
* one confirming question per value of every slot ("Should I deliver a coke?", `confirm_cost`),
* one `serve(I, R, P)` per request.

Questions do not change the state; serving moves to success with probability `T^D[s, j]` (the
knowledge base's delivery success, which includes the navigation) and to failure otherwise, so
the expected reward of serving `j` in state `s` is
``R(s, serve j) = success_reward * T^D[s, j] - failure_penalty * (1 - T^D[s, j])``.

Observations are one flat set: every value of every slot, then ``yes``, ``no``, ``unknown``. A
general question about a slot observes a value of that slot or ``unknown``; a confirmation
observes ``yes``/``no``/``unknown``; the opening request sentence observes every slot at once,
each through the same channel as its general question. The channel comes from
`ObservationParams` (recogniser error rates), never from the policy code.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from assistant.dialog.confusion import SlotConfusion, column
from assistant.dialog.solver import Pomdp
from bus.errors import BadInputError
from speech.protocols import SLOTS, Vocabulary

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
RequestTuple = tuple[str, str, str]

FLAT_MEMORY_LIMIT = 8e9
"""Bytes of the flat POMDP's [A, S, S] transition array beyond which `build_model` refuses
(7,500 requests would need 3.4 TB): the summary-space manager (`--dialog scaled`) has none."""


def flat_transition_bytes(n_requests: int, n_values: int) -> float:
    """Bytes of the flat POMDP's [A, S, S] transition array (`FLAT_MEMORY_LIMIT`).

    A = 3 asks + `n_values` confirmations + `n_requests` serves; S = the requests + success
    + failure.
    """
    return float((len(SLOTS) + n_values + n_requests) * (n_requests + 2) ** 2 * 8)


@dataclass(frozen=True, slots=True)
class ObservationParams:
    """Recogniser error rates the observation model is built from (simulated or calibrated).

    A general question about a slot with `m` values is answered with `unknown` with probability
    `value_unknown`; otherwise the true value is heard with probability `value_accuracy` and each
    other value with `(1 - value_accuracy) / (m - 1)`. A confirmation is answered `unknown` with
    probability `confirm_unknown`; otherwise the true answer (yes when the value is right) is
    heard with probability `confirm_accuracy` and the opposite one otherwise.

    The per-slot fields override the pooled rates slot by slot. The confidence bins refine the
    accuracy of one recognition by the confidence the recogniser gave it: the belief update of
    a heard value (or yes/no) uses `accuracy_of(slot, confidence)`, while the policy is planned
    on the rates pooled over confidence (the POMDP's observations carry no confidence).
    """

    value_accuracy: float = 0.7
    """P(the true value is heard | a value is heard), general questions and the opening."""
    value_unknown: float = 0.1
    """P(nothing usable is heard) for a general question or a slot of the opening."""
    confirm_accuracy: float = 0.85
    """P(the true yes/no is heard | yes or no is heard)."""
    confirm_unknown: float = 0.05
    """P(nothing usable is heard) for a confirming question."""
    slot_accuracy: tuple[tuple[str, float], ...] = ()
    """Per-slot overrides of `value_accuracy`, (slot, accuracy) pairs: a channel defined per
    slot (e.g. the experiments' `experiments.table1.SIM_PARAMS`, or a calibration's per-slot
    rates); empty: `value_accuracy` on every slot."""
    slot_unknown: tuple[tuple[str, float], ...] = ()
    """Per-slot overrides of `value_unknown`, (slot, rate) pairs; empty: `value_unknown`."""
    value_bins: tuple[tuple[float, float, float], ...] = ()
    """Confidence bins of heard values, (low, high, accuracy): P(the heard value is right | a
    value was heard with a confidence in [low, high)) over every slot (the top bin includes
    its high edge). A confidence in no bin (a thin bin is left out) keeps the slot's rate."""
    confirm_bins: tuple[tuple[float, float, float], ...] = ()
    """The same for a heard yes/no and `confirm_accuracy`."""
    slot_bins: tuple[tuple[str, float, float, float], ...] = ()
    """Confidence bins of one slot, (slot, low, high, accuracy): P(the heard value of `slot` is
    right | it was heard with a confidence in [low, high)). Where a slot has its own bin, that
    accuracy is used as it is; a calibration measures them (`assistant.dialog.calibrated`),
    because how much a confidence says differs by slot (a heard item was never wrong at any
    confidence in the shipped calibration, a heard room often was at a middling one)."""
    confusion: tuple[SlotConfusion, ...] = ()
    """Per slot, counts of (said, heard, confidence bin) (`confusion.SlotConfusion`)."""
    confusion_strength: float = math.inf
    """Recognitions the accuracy rule is worth against the `confusion` counts (> 0)."""

    def confusion_of(self, slot: str) -> SlotConfusion | None:
        """The slot's confusion counts (None: not measured)."""
        return next((c for c in self.confusion if c.slot == slot), None)

    def accuracy_of(self, slot: str, confidence: float | None = None) -> float:
        """P(the true value of `slot` is heard | a value is heard [with this confidence]).

        With a confidence in one of the slot's own `slot_bins`, that bin's accuracy. Otherwise,
        with a confidence in one of `value_bins`, the slot's accuracy is moved by that bin's
        evidence: its odds times the bin's odds over the pooled odds (`value_accuracy`), as if
        slot and confidence were independent signs of a right recognition.
        """
        if confidence is not None:
            c = float(confidence)
            for name, low, high, bin_acc in self.slot_bins:
                if name == slot and (low <= c < high or c == high == 1.0):
                    return float(bin_acc)
        acc = float(dict(self.slot_accuracy).get(slot, self.value_accuracy))
        return _in_bin(acc, self.value_bins, confidence, self.value_accuracy)

    def unknown_of(self, slot: str) -> float:
        """P(nothing usable is heard) for a general question about `slot` or its opening part."""
        return float(dict(self.slot_unknown).get(slot, self.value_unknown))

    def confirm_accuracy_at(self, confidence: float | None = None) -> float:
        """P(the true yes/no is heard | yes or no is heard [with this confidence])."""
        return _in_bin(self.confirm_accuracy, self.confirm_bins, confidence,
                       self.confirm_accuracy)

    def __post_init__(self) -> None:
        """Reject rates outside [0, 1] (one-line message naming the field)."""
        for name in ("value_accuracy", "value_unknown", "confirm_accuracy", "confirm_unknown"):
            v = float(getattr(self, name))
            if not 0.0 <= v <= 1.0:
                raise BadInputError(f"ObservationParams.{name} must be in [0, 1], not {v}")
        for slot, v in self.slot_accuracy:
            if not 0.0 <= float(v) <= 1.0:
                raise BadInputError(f"ObservationParams.slot_accuracy[{slot}] must be in "
                                    f"[0, 1], not {v}")
        for slot, v in self.slot_unknown:
            if not 0.0 <= float(v) < 1.0:
                raise BadInputError(f"ObservationParams.slot_unknown[{slot}] must be in "
                                    f"[0, 1), not {v}")
        for field_name in ("value_bins", "confirm_bins"):
            for low, high, v in getattr(self, field_name):
                if not (0.0 <= low < high <= 1.0 and 0.0 <= float(v) <= 1.0):
                    raise BadInputError(f"ObservationParams.{field_name}: bin [{low}, {high}) "
                                        f"with accuracy {v} is not a bin of [0, 1]")
        for slot, low, high, v in self.slot_bins:
            if not (0.0 <= low < high <= 1.0 and 0.0 <= float(v) <= 1.0):
                raise BadInputError(f"ObservationParams.slot_bins: {slot} bin [{low}, {high}) "
                                    f"with accuracy {v} is not a bin of [0, 1]")
        if not float(self.confusion_strength) > 0.0:
            raise BadInputError("ObservationParams.confusion_strength must be positive, not "
                                f"{self.confusion_strength}")
        if self.value_unknown >= 1.0 or self.confirm_unknown >= 1.0:
            raise BadInputError("ObservationParams: an unknown rate of 1 makes questions useless")

    @classmethod
    def calibrate(
        cls, value_counts: tuple[int, int, int], confirm_counts: tuple[int, int, int],
        prior_weight: float = 1.0,
    ) -> ObservationParams:
        """Estimate the rates from counted real recognitions (Laplace-smoothed).

        Args:
            value_counts: (right value heard, wrong value heard, unknown) over general questions.
            confirm_counts: (right answer, wrong answer, unknown) over confirmations.
            prior_weight: Pseudo-count added to every cell.

        Returns:
            The calibrated parameters.
        """
        vr, vw, vu = (c + prior_weight for c in value_counts)
        cr, cw, cu = (c + prior_weight for c in confirm_counts)
        return cls(vr / (vr + vw), vu / (vr + vw + vu), cr / (cr + cw), cu / (cr + cw + cu))


def _logit(p: float) -> float:
    q = min(max(p, 1e-9), 1.0 - 1e-9)
    return math.log(q / (1.0 - q))


def _in_bin(acc: float, bins: Sequence[tuple[float, float, float]], confidence: float | None,
            pooled: float) -> float:
    """`acc` moved by the evidence of the bin `confidence` falls in (`accuracy_of`)."""
    if confidence is None:
        return acc
    c = float(confidence)
    for low, high, bin_acc in bins:
        if low <= c < high or (c == high == 1.0):
            z = _logit(acc) + _logit(bin_acc) - _logit(pooled)
            return 1.0 / (1.0 + math.exp(-z))
    return acc


TYPED = ObservationParams(value_accuracy=0.99, value_unknown=0.01, confirm_accuracy=0.999,
                          confirm_unknown=0.005)
"""The channel of a person typing (`run` with typed or `--script` input, `chat`): an
assumption, not a calibration. A typed word of the grammar is parsed exactly, so what remains
is a typo or a slip that lands on another value (1 %) or on no word of the grammar (`unknown`,
1 %); a typed yes or no is one word (0.1 %, 0.5 %). A typed conversation needs its own
channel because the speech rates (the defaults: 70 % of heard values right) make the robot
doubt what was typed exactly: it asks the same confirmation again after a clear "yes".
docs/calibration.md states the rates, docs/results.md what `benchmarks/bench_runtime.py` counts."""


class ActionKind(enum.Enum):
    """The three kinds of POMDP action (the opening request is not a policy action)."""

    ASK = "ask"
    CONFIRM = "confirm"
    SERVE = "serve"


@dataclass(frozen=True, slots=True)
class ActionSpec:
    """One POMDP action: what it asks or serves."""

    kind: ActionKind
    slot: str | None = None
    """ASK / CONFIRM: the slot."""
    value: str | None = None
    """CONFIRM: the value confirmed."""
    request: int = -1
    """SERVE: index of the served request."""


@dataclass(frozen=True, slots=True)
class DialogModel:
    """The dialog POMDP of one knowledge-base version (build it with `build_model`)."""

    requests: tuple[RequestTuple, ...]
    values: tuple[tuple[str, ...], ...]
    """Per slot (in `SLOTS` order) its values."""
    value_index: IntArray
    """[n, 3]: index of each request's value within each slot."""
    prior: FloatArray
    """[n]: the joint prior over requests (from P-log)."""
    td: FloatArray
    """[n, n]: T^D[i, j] = P(request i is fulfilled | serve(j))."""
    params: ObservationParams
    actions: tuple[ActionSpec, ...]
    observations: tuple[str, ...]
    """Observation labels: "slot=value" for each value, then "yes", "no", "unknown"."""
    obs_prob: FloatArray
    """[A, n, O]: O(o | s, a) for questions (serve rows are unused and set to "unknown")."""
    obs_mask: npt.NDArray[np.bool_]
    """[A, O]: which observations an action can produce (restricts the solver's backups)."""
    reward: FloatArray
    """[A, n]: expected immediate reward R(s, a)."""
    gamma: float
    max_turns: int
    ask_cost: float
    confirm_cost: float
    success_reward: float
    failure_penalty: float
    pomdp: Pomdp = field(repr=False)
    """The generic POMDP (requests + success + failure) the solver works on."""

    @property
    def n(self) -> int:
        """Number of request states."""
        return len(self.requests)

    @property
    def slots(self) -> tuple[str, ...]:
        """The slot names, in order."""
        return SLOTS

    @property
    def unknown(self) -> int:
        """Index of the ``unknown`` observation."""
        return len(self.observations) - 1

    @property
    def yes(self) -> int:
        """Index of the ``yes`` observation."""
        return len(self.observations) - 3

    @property
    def no(self) -> int:
        """Index of the ``no`` observation."""
        return len(self.observations) - 2

    def slot_offset(self, slot: str) -> int:
        """Index of a slot's first value among the observations."""
        k = SLOTS.index(slot)
        return sum(len(v) for v in self.values[:k])

    def value_obs(self, slot: str, value: str) -> int:
        """The observation index of hearing `value` for `slot` (unknown if not a value)."""
        vals = self.values[SLOTS.index(slot)]
        if value not in vals:
            return self.unknown
        return self.slot_offset(slot) + vals.index(value)

    def serve_index(self, request: int) -> int:
        """The action index of serving request `request`."""
        return len(self.actions) - self.n + request

    def slot_likelihood(self, slot: str, heard: str | None, confidence: float | None = None
                        ) -> FloatArray:
        """P(hearing `heard` for `slot` | s) over requests, through the general-question channel.

        `heard=None` (nothing usable) gives the constant `unknown_of(slot)`. With a
        `confidence`, the accuracy is that of its confidence bin
        (`ObservationParams.accuracy_of`); without one, the pooled rate the policy plans on.
        """
        return heard_value_likelihood(self.params, self.values, self.value_index, slot, heard,
                                      confidence)

    def confirm_likelihood(self, action: int, yes: bool, confidence: float | None = None
                           ) -> FloatArray:
        """P(hearing yes (or no) | s) over requests for confirming action `action`.

        Without a `confidence` (or with no confirmation bins) it is the model's `obs_prob`
        row; with one, the accuracy of its bin (`ObservationParams.confirm_accuracy_at`).
        """
        row = self.obs_prob[action, :, self.yes if yes else self.no]
        if confidence is None or not self.params.confirm_bins:
            return np.asarray(row, dtype=np.float64)
        return heard_answer_likelihood(self.params, self.values, self.value_index,
                                       self.actions[action], yes,
                                       self.params.confirm_accuracy_at(confidence))


def heard_value_likelihood(params: ObservationParams, values: Sequence[Sequence[str]],
                           value_index: IntArray, slot: str, heard: str | None,
                           confidence: float | None = None) -> FloatArray:
    """P(hearing `heard` for `slot` | s) over requests, through the general-question channel.

    The one form of the flat (`DialogModel.slot_likelihood`) and the summary-space
    (`scaled_model.slot_likelihood`) models: `heard=None` (nothing usable) gives the constant
    `unknown_of(slot)`; a heard value is right at `accuracy_of(slot, confidence)` and each
    other value of the slot shares the rest, uniformly, or as the slot's measured confusion
    counts smoothed towards that rule say (`confusion.column`; counts of the confidence's bin,
    of every bin without one). Over the heard values and nothing usable it sums to 1 per state.
    """
    k = SLOTS.index(slot)
    unk = params.unknown_of(slot)
    if heard is None or heard not in values[k]:
        return np.full(len(value_index), unk)
    col = column(params.confusion_of(slot), values[k], heard, params.accuracy_of(slot, confidence),
                 params.confusion_strength, confidence)
    return np.asarray((1.0 - unk) * col[value_index[:, k]], dtype=np.float64)


def heard_answer_likelihood(params: ObservationParams, values: Sequence[Sequence[str]],
                            value_index: IntArray, spec: ActionSpec, yes: bool, accuracy: float
                            ) -> FloatArray:
    """P(hearing yes (or no) | s) over requests for confirming `spec`, right at `accuracy`."""
    k = SLOTS.index(spec.slot or "")
    match = value_index[:, k] == list(values[k]).index(spec.value or "")
    heard = 1.0 - params.confirm_unknown
    return np.asarray(heard * np.where(match == yes, accuracy, 1.0 - accuracy),
                      dtype=np.float64)


def _obs_labels(values: Sequence[Sequence[str]]) -> tuple[str, ...]:
    labels = [f"{slot}={v}" for slot, vals in zip(SLOTS, values, strict=True) for v in vals]
    return (*labels, "yes", "no", "unknown")


def action_specs(values: Sequence[Sequence[str]], n: int) -> tuple[ActionSpec, ...]:
    """The flat model's action layout: asks, confirmations, serves (`protocols`)."""
    return (
        *(ActionSpec(ActionKind.ASK, slot=s) for s in SLOTS),
        *(ActionSpec(ActionKind.CONFIRM, slot=s, value=v)
          for s, vals in zip(SLOTS, values, strict=True) for v in vals),
        *(ActionSpec(ActionKind.SERVE, request=j) for j in range(n)),
    )


def build_model(
    requests: Sequence[Any],
    prior: npt.ArrayLike,
    delivery_success: npt.ArrayLike,
    params: ObservationParams | None = None,
    *,
    vocabulary: Vocabulary | None = None,
    ask_cost: float = 2.0,
    confirm_cost: float = 1.5,
    success_reward: float = 80.0,
    failure_penalty: float = 80.0,
    gamma: float = 1.0,
    max_turns: int = 20,
    serve_extra: npt.ArrayLike | None = None,
) -> DialogModel:
    """Build the dialog POMDP from the knowledge base's pieces.

    Args:
        requests: The requests in the knowledge base's order: objects with `item`, `room`,
            `person` attributes (``reasoning.requests.Request``) or 3-tuples.
        prior: [n] joint prior over the requests (normalised here).
        delivery_success: [n, n] T^D (rows: true request, columns: served request).
        params: Recogniser error rates (default `ObservationParams()`).
        vocabulary: Slot values; default: the values that occur in `requests`, in first-seen
            order.
        ask_cost: Cost of a general question.
        confirm_cost: Cost of a confirming question.
        success_reward: Reward of a fulfilled serve.
        failure_penalty: Penalty of an unfulfilled serve (positive number).
        gamma: Discount factor (1: the dialog is a finite-horizon, undiscounted problem).
        max_turns: Questions after which the most likely request is served (truncation).
        serve_extra: Optional [n, n] reward added to serving j when i is true (e.g. the
            expected navigation reward of the delivery, so the policy optimises the same
            overall reward an experiment reports); default none: the paper's
            ``80 T^D - 80 (1 - T^D)`` alone.

    Returns:
        The model; raises BadInputError on inconsistent shapes or values.
    """
    reqs = tuple(_as_tuple(r) for r in requests)
    n = len(reqs)
    if n == 0:
        raise BadInputError("dialog model: the knowledge base lists no requests")
    if len(set(reqs)) != n:
        raise BadInputError("dialog model: duplicate requests")
    if vocabulary is not None:
        values = tuple(tuple(vocabulary.values(s)) for s in SLOTS)
    else:
        values = tuple(tuple(dict.fromkeys(r[k] for r in reqs)) for k in range(len(SLOTS)))
    need = flat_transition_bytes(n, sum(len(v) for v in values))
    if need > FLAT_MEMORY_LIMIT:
        raise BadInputError(f"dialog model: the flat POMDP over {n} requests needs "
                            f"{need / 1e9:,.0f} GB; use --dialog scaled (or auto)")
    pr = np.asarray(prior, dtype=np.float64).reshape(-1)
    td = np.asarray(delivery_success, dtype=np.float64)
    if pr.shape != (n,) or np.any(pr < 0) or not np.isfinite(pr).all() or pr.sum() <= 0:
        raise BadInputError(f"dialog model: prior must be {n} non-negative numbers")
    if td.shape != (n, n) or np.any(td < 0) or np.any(td > 1) or not np.isfinite(td).all():
        raise BadInputError(f"dialog model: delivery_success must be an {n}x{n} matrix in [0, 1]")
    if not 0.0 < gamma <= 1.0:
        raise BadInputError(f"dialog model: gamma must be in (0, 1], not {gamma}")
    if max_turns < 1:
        raise BadInputError(f"dialog model: max_turns must be at least 1, not {max_turns}")
    extra = np.zeros((n, n)) if serve_extra is None else np.asarray(serve_extra, dtype=np.float64)
    if extra.shape != (n, n) or not np.isfinite(extra).all():
        raise BadInputError(f"dialog model: serve_extra must be a finite {n}x{n} matrix")
    params = params or ObservationParams()
    try:
        vidx = np.array([[values[k].index(r[k]) for k in range(3)] for r in reqs], dtype=np.int64)
    except ValueError as exc:
        raise BadInputError(f"dialog model: a request uses a value outside the vocabulary: {exc}"
                            ) from None
    actions = action_specs(values, n)
    labels = _obs_labels(values)
    n_obs, n_act = len(labels), len(actions)
    unknown, yes, no = n_obs - 1, n_obs - 3, n_obs - 2
    obs = np.zeros((n_act, n, n_obs))
    mask = np.zeros((n_act, n_obs), dtype=bool)
    reward = np.zeros((n_act, n))
    offsets = np.cumsum([0, *(len(v) for v in values)])
    p = params
    for a, spec in enumerate(actions):
        if spec.kind is ActionKind.ASK:
            slot = spec.slot or ""
            k = SLOTS.index(slot)
            for j, v in enumerate(values[k]):
                obs[a, :, offsets[k] + j] = heard_value_likelihood(p, values, vidx, slot, v)
            obs[a, :, unknown] = p.unknown_of(slot)
            mask[a, offsets[k]:offsets[k + 1]] = True
            mask[a, unknown] = True
            reward[a] = -ask_cost
        elif spec.kind is ActionKind.CONFIRM:
            obs[a, :, yes] = heard_answer_likelihood(p, values, vidx, spec, True,
                                                     p.confirm_accuracy)
            obs[a, :, no] = (1 - p.confirm_unknown) - obs[a, :, yes]
            obs[a, :, unknown] = p.confirm_unknown
            mask[a, [yes, no, unknown]] = True
            reward[a] = -confirm_cost
        else:
            obs[a, :, unknown] = 1.0
            mask[a, unknown] = True
            reward[a] = success_reward * td[:, spec.request] - failure_penalty * (
                1 - td[:, spec.request]) + extra[:, spec.request]
    pomdp = _generic(obs, mask, reward, td, n, n_act, gamma, actions)
    return DialogModel(
        requests=reqs, values=values, value_index=vidx, prior=pr / pr.sum(), td=td,
        params=params, actions=actions, observations=labels, obs_prob=obs, obs_mask=mask,
        reward=reward, gamma=float(gamma), max_turns=int(max_turns), ask_cost=float(ask_cost),
        confirm_cost=float(confirm_cost), success_reward=float(success_reward),
        failure_penalty=float(failure_penalty), pomdp=pomdp,
    )


def _generic(obs: FloatArray, mask: npt.NDArray[np.bool_], reward: FloatArray, td: FloatArray,
             n: int, n_act: int, gamma: float, actions: Sequence[ActionSpec]) -> Pomdp:
    """The same POMDP with explicit success/failure states, for the generic solver."""
    s_all = n + 2
    trans = np.zeros((n_act, s_all, s_all))
    o_all = np.zeros((n_act, s_all, obs.shape[2]))
    r_all = np.zeros((n_act, s_all))
    unknown = obs.shape[2] - 1
    for a, spec in enumerate(actions):
        trans[a, n, n] = trans[a, n + 1, n + 1] = 1.0
        o_all[a, n:, unknown] = 1.0
        r_all[a, :n] = reward[a]
        if spec.kind is ActionKind.SERVE:
            trans[a, np.arange(n), n] = td[:, spec.request]
            trans[a, np.arange(n), n + 1] = 1.0 - td[:, spec.request]
        else:
            trans[a, np.arange(n), np.arange(n)] = 1.0
        o_all[a, :n] = obs[a]
    terminal = np.zeros(s_all, dtype=bool)
    terminal[n:] = True
    return Pomdp(transition=trans, observation=o_all, reward=r_all, gamma=gamma,
                 terminal=terminal, obs_mask=mask)


def _as_tuple(r: Any) -> RequestTuple:
    if isinstance(r, tuple | list) and len(r) == 3:
        return (str(r[0]), str(r[1]), str(r[2]))
    try:
        return (str(r.item), str(r.room), str(r.person))
    except AttributeError:
        raise BadInputError(f"dialog model: {r!r} is not a request (item, room, person)"
                            ) from None

"""The dialog's request space in O(n) memory: exact belief updates and serve rewards by room.

The flat `pomdp.DialogModel` keeps [A, n, O] observation and [n, n] T^D arrays: 7,500 requests
would need gigabytes. Here nothing is quadratic in the requests:

* the observation model is the flat one's, in closed form from each request's slot values
  (`likelihood`): a general question about a slot with m values hears the true value with
  ``(1 - u) * accuracy``, each other value with ``(1 - u) * (1 - accuracy) / (m - 1)`` and
  ``unknown`` with ``u``, the slot's unknown rate (``unknown_of``);
  a confirmation hears yes/no through ``confirm_accuracy`` and ``unknown`` with
  ``confirm_unknown``. So a Bayes update costs O(n) and gives the flat model's belief.
* the serve reward ``R(i, serve j)`` depends on whether i is j and otherwise on the rooms of i
  and j only (T^D and the moves of a delivery are the rooms' legs), so `RoomServe` keeps [n]
  right-serve rewards and an [R, R] table of wrong-serve rewards; the expected reward of a
  serve at belief b is ``b_j R(j, j) + sum_i!=j b_i W[room_i, room_j]``, O(n).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from assistant.dialog.belief import OPENING
from assistant.dialog.pomdp import (
    ActionKind,
    ActionSpec,
    DialogModel,
    ObservationParams,
    action_specs,
    heard_answer_likelihood,
    heard_value_likelihood,
)
from bus.errors import BadInputError
from speech.protocols import SLOTS, Observation, ObservationKind, Vocabulary

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


def grouped(beliefs: FloatArray, group: IntArray, size: int) -> FloatArray:
    """[m, size]: each belief's mass per group (`group`: [n] group index of each request)."""
    m = beliefs.shape[0]
    if m == 1:  # the runtime's one dialog: no [m, n] key array
        one = np.bincount(group, weights=beliefs[0], minlength=size)
        return np.asarray(one, dtype=np.float64)[None, :]
    keys = (np.arange(m)[:, None] * size + group[None, :]).ravel()
    out = np.bincount(keys, weights=beliefs.ravel(), minlength=m * size)
    return np.asarray(out, dtype=np.float64).reshape(m, size)


@dataclass(frozen=True, slots=True)
class RoomServe:
    """Serve rewards by room: ``R(j, serve j) = right[j]``, ``R(i, serve j) = wrong[r_i, r_j]``."""

    room_of: IntArray
    """[n]: each request's room index."""
    right: FloatArray
    """[n]: the reward of serving request j when j is true."""
    wrong: FloatArray
    """[R, R]: the reward of serving a request in room r_j when another one in r_i is true."""
    gain: FloatArray = field(init=False, repr=False)
    """[n]: ``right[j] - wrong[r_j, r_j]``, what being right adds (computed once)."""

    def __post_init__(self) -> None:
        """Precompute `gain` (the serve decision's per-request term)."""
        object.__setattr__(self, "gain", np.asarray(
            self.right - self.wrong[self.room_of, self.room_of], dtype=np.float64))

    def expected(self, b: FloatArray, j: int) -> float:
        """E_b[R(., serve j)] = sum_i b_i R(i, serve j)."""
        rj = int(self.room_of[j])
        by_room = np.bincount(self.room_of, weights=b, minlength=self.wrong.shape[0])
        return float(b[j] * self.gain[j] + by_room @ self.wrong[:, rj])

    def best_batch(self, beliefs: FloatArray) -> tuple[IntArray, FloatArray]:
        """Per belief the serve with the highest expected reward and that reward ([m] each).

        ``E_b[R(., j)] = b_j (R(j, j) - W[r_j, r_j]) + (room mass of b @ W)[r_j]`` for every j
        at once: O(n + R^2) per belief.
        """
        by_room = grouped(beliefs, self.room_of, self.wrong.shape[0])
        values = beliefs * self.gain[None, :] + (by_room @ self.wrong)[:, self.room_of]
        best = np.argmax(values, axis=1).astype(np.int64)
        return best, values[np.arange(beliefs.shape[0]), best]

    @classmethod
    def of_model(cls, model: DialogModel) -> RoomServe:
        """Read the serve rewards of a flat model (exact when they depend on rooms only)."""
        rooms = model.value_index[:, SLOTS.index("room")]
        n_rooms = len(model.values[SLOTS.index("room")])
        serve0 = model.serve_index(0)
        right = np.array([model.reward[serve0 + j, j] for j in range(model.n)])
        wrong = np.zeros((n_rooms, n_rooms))
        for rj in range(n_rooms):
            js = np.flatnonzero(rooms == rj)
            if js.size == 0:
                continue
            j = int(js[0])
            for ri in range(n_rooms):
                others = np.flatnonzero((rooms == ri) & (np.arange(model.n) != j))
                if others.size:
                    wrong[ri, rj] = model.reward[serve0 + j, int(others[0])]
        return cls(rooms.astype(np.int64), right, wrong)


@dataclass(frozen=True, slots=True)
class ScaledModel:
    """The requests, their prior, the channel and the serve rewards, with O(n) arrays only."""

    requests: tuple[tuple[str, str, str], ...]
    values: tuple[tuple[str, ...], ...]
    value_index: IntArray
    prior: FloatArray
    params: ObservationParams
    actions: tuple[ActionSpec, ...]
    serve: RoomServe
    ask_cost: float
    confirm_cost: float
    max_turns: int

    @property
    def n(self) -> int:
        """Number of requests."""
        return len(self.requests)

    @property
    def slots(self) -> tuple[str, ...]:
        """The slot names, in order."""
        return SLOTS

    def serve_index(self, request: int) -> int:
        """The action index of serving request `request`."""
        return len(self.actions) - self.n + request


def of_model(model: DialogModel) -> ScaledModel:
    """The scaled view of a flat model (the same requests, prior, channel and rewards)."""
    return ScaledModel(model.requests, model.values, model.value_index, model.prior,
                       model.params, model.actions, RoomServe.of_model(model), model.ask_cost,
                       model.confirm_cost, model.max_turns)


def request_grid(vocabulary: Vocabulary) -> IntArray:
    """[n, 3] each request's (item, room, person) value indices (column 1: its room).

    Item-major, then room, then person: the order of `KnowledgeBase.requests()`.
    """
    sizes = [len(vocabulary.values(s)) for s in SLOTS]
    return np.indices(sizes).reshape(3, -1).T.astype(np.int64)


def build_scaled(vocabulary: Vocabulary, prior: npt.ArrayLike, serve: RoomServe,
                 params: ObservationParams, *, ask_cost: float = 2.0,
                 confirm_cost: float = 1.5, max_turns: int = 20) -> ScaledModel:
    """The scaled model over every request of `vocabulary` (item-major, then room, person).

    Raises:
        BadInputError: A prior or serve table of the wrong shape.
    """
    values = tuple(tuple(vocabulary.values(s)) for s in SLOTS)
    sizes = [len(v) for v in values]
    n = int(np.prod(sizes))
    grid = request_grid(vocabulary)
    reqs = tuple((values[0][i], values[1][r], values[2][p]) for i, r, p in grid)
    pr = np.asarray(prior, dtype=np.float64).reshape(-1)
    if pr.shape != (n,) or np.any(pr < 0) or not np.isfinite(pr).all() or pr.sum() <= 0:
        raise BadInputError(f"scaled dialog model: prior must be {n} non-negative numbers")
    if serve.right.shape != (n,) or serve.wrong.shape != (sizes[1], sizes[1]):
        raise BadInputError("scaled dialog model: serve rewards do not fit the vocabulary")
    return ScaledModel(reqs, values, grid, pr / pr.sum(), params, action_specs(values, n),
                       serve, float(ask_cost), float(confirm_cost), int(max_turns))


def slot_likelihood(model: ScaledModel, slot: str, heard: str | None,
                    confidence: float | None = None) -> FloatArray:
    """P(hearing `heard` for `slot` | s) over requests (`pomdp.heard_value_likelihood`)."""
    return heard_value_likelihood(model.params, model.values, model.value_index, slot, heard,
                                  confidence)


def likelihood(model: ScaledModel, action: int, obs: Observation) -> FloatArray:
    """O(o | s, a) over the requests: `belief.likelihood` of the flat model, in closed form.

    Every slot heard counts, also those a general question did not ask about (a whole request
    given as the answer), each at the opening's accuracy of that slot.
    """
    if action != OPENING and model.actions[action].kind is ActionKind.SERVE:
        return np.ones(model.n)
    p = model.params
    if obs.kind is ObservationKind.VALUES:
        heard = {s: v for s, v in obs.slots.items() if s in SLOTS}
        if action != OPENING and not heard:
            return _unknown(model, action)
        lik = np.ones(model.n)
        for slot, value in heard.items():
            lik = lik * slot_likelihood(model, slot, value, obs.confidence)
        return lik
    if action == OPENING:
        return np.ones(model.n)
    spec = model.actions[action]
    if spec.kind is ActionKind.CONFIRM and obs.kind in (ObservationKind.YES, ObservationKind.NO):
        return heard_answer_likelihood(p, model.values, model.value_index, spec,
                                       obs.kind is ObservationKind.YES,
                                       p.confirm_accuracy_at(obs.confidence))
    return _unknown(model, action)


def _unknown(model: ScaledModel, action: int) -> FloatArray:
    spec = model.actions[action]
    rate = (model.params.confirm_unknown if spec.kind is ActionKind.CONFIRM
            else model.params.unknown_of(spec.slot or ""))
    return np.full(model.n, rate)


def update(b: FloatArray, action: int, obs: Observation, model: ScaledModel) -> FloatArray:
    """Bayes' rule ``b'(s) ∝ O(o | s, a) b(s)`` (questions keep the request; see belief.update).

    A zero-probability observation leaves the belief unchanged.
    """
    post = likelihood(model, action, obs) * np.asarray(b, dtype=np.float64)
    total = post.sum()
    if not np.isfinite(total) or total <= 0.0:
        return np.array(b, dtype=np.float64, copy=True)
    return np.asarray(post / total, dtype=np.float64)

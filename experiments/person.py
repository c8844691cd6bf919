"""A simulated person: answers the robot truthfully through a noisy channel, seeded.

The person's channel (`ObservationParams`) is the simulated world's truth; the dialog model's
parameters are what the robot believes about its recogniser. They are the same by default, and
differ when an experiment wants a miscalibrated robot.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
import numpy.typing as npt

from assistant.dialog.pomdp import DialogModel, ObservationParams, build_model
from speech.protocols import SLOTS, Expectation, Observation, ObservationKind, PromptKind

IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True, slots=True)
class PersonChannel:
    """O(o | s, a) of the simulated world, on the same actions and observations as a model."""

    obs_prob: npt.NDArray[np.float64]
    """[A, n, O]."""
    model: DialogModel

    @classmethod
    def of(cls, model: DialogModel, params: ObservationParams | None = None) -> PersonChannel:
        """The channel with `params` (default: the model's own parameters)."""
        if params is None or params == model.params:
            return cls(model.obs_prob, model)
        other = build_model(model.requests, model.prior, model.td, params,
                            ask_cost=model.ask_cost, confirm_cost=model.confirm_cost)
        return cls(other.obs_prob, model)

    def sample(self, truth: IntArray, actions: IntArray, rng: np.random.Generator) -> IntArray:
        """One observation index per dialog for true requests `truth` after `actions`."""
        probs = self.obs_prob[actions, truth]                     # [m, O]
        cum = np.cumsum(probs, axis=1)
        u = rng.random((len(truth), 1)) * cum[:, -1:]
        return np.asarray(np.minimum(np.sum(cum <= u, axis=1), probs.shape[1] - 1),
                          dtype=np.int64)


class SimulatedPerson:
    """One person with one true request, answering `Expectation`s with `Observation`s."""

    def __init__(self, request: tuple[str, str, str], model: DialogModel,
                 rng: np.random.Generator, params: ObservationParams | None = None) -> None:
        """Create the person.

        Args:
            request: The true (item, room, person).
            model: The dialog model (for its vocabulary and action layout).
            rng: Source of every draw.
            params: The channel's error rates (default: the model's).
        """
        self.request = tuple(request)
        self.model = model
        self.truth = model.requests.index(self.request)
        self.channel = PersonChannel.of(model, params)
        self.rng = rng

    def _slot_obs(self, slot: str) -> int:
        return int(self.channel.sample(np.array([self.truth]),
                                       np.array([SLOTS.index(slot)]), self.rng)[0])

    def answer(self, expect: Expectation) -> Observation:
        """The person's (noisy) answer to what the robot asked."""
        m = self.model
        if expect.kind is PromptKind.REQUEST:
            heard = {}
            for slot in SLOTS:
                o = self._slot_obs(slot)
                if o != m.unknown:
                    heard[slot] = m.observations[o].split("=", 1)[1]
            if not heard:
                return Observation.unknown()
            return Observation(ObservationKind.VALUES, MappingProxyType(heard))
        if expect.kind is PromptKind.ASK_SLOT and expect.slot is not None:
            o = self._slot_obs(expect.slot)
            if o == m.unknown:
                return Observation.unknown()
            value = m.observations[o].split("=", 1)[1]
            return Observation(ObservationKind.VALUES, MappingProxyType({expect.slot: value}))
        if expect.kind is PromptKind.CONFIRM and expect.slot and expect.value:
            k = SLOTS.index(expect.slot)
            a = len(SLOTS) + m.slot_offset(expect.slot) + m.values[k].index(expect.value)
            o = int(self.channel.sample(np.array([self.truth]), np.array([a]), self.rng)[0])
            if o == m.yes:
                return Observation(ObservationKind.YES)
            if o == m.no:
                return Observation(ObservationKind.NO)
        return Observation.unknown()

"""How often the belief after the opening names each slot's said value (`speech-eval --json`).

The recogniser's 1-best slot accuracy says how often it heard a slot right. What the dialog acts
on is the belief after the opening: the knowledge base's prior over the requests times the
opening observation's likelihood (`belief.update` with `belief.OPENING`, the same in the flat
and the scaled managers). A slot the recogniser missed can still be right there (Bob's office
is room two), and a slot heard at a low confidence can lose to the prior. Per slot said in an
opening request, this counts both:

* ``one_best``: the 1-best hypothesis heard the said value for the slot;
* ``belief_top``: the said value is the slot's most likely value in the belief after the
  opening, strictly (a tie at the top, as under a uniform prior with nothing heard, is not
  right).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from assistant.dialog.pomdp import ObservationParams, heard_value_likelihood
from speech.protocols import SLOTS, Observation, ObservationKind

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

TIE = 1e-9
"""Marginals closer than this are a tie (the sums of a uniform prior differ by rounding)."""


def opening_belief(prior: FloatArray, values: Sequence[Sequence[str]], value_index: IntArray,
                   params: ObservationParams, obs: Observation) -> FloatArray:
    """The belief after the opening observation `obs` from `prior` (`belief.update`'s rule).

    Args:
        prior: [n] the knowledge base's prior over the requests.
        values: Per slot (`SLOTS` order) its values.
        value_index: [n, 3] each request's value index per slot.
        params: The channel the dialog hears through.
        obs: The opening's observation.
    """
    b = np.asarray(prior, dtype=np.float64)
    lik = np.ones(b.size)
    if obs.kind is ObservationKind.VALUES:
        for slot, value in obs.slots.items():
            if slot in SLOTS:
                lik = lik * heard_value_likelihood(params, values, value_index, slot, value,
                                                   obs.confidence)
    post = lik * b
    total = post.sum()
    if not np.isfinite(total) or total <= 0.0:
        return np.asarray(b / b.sum(), dtype=np.float64)
    return np.asarray(post / total, dtype=np.float64)


@dataclass(frozen=True, slots=True)
class SlotScore:
    """One slot's figures over the opening requests that name it."""

    said: int
    """Opening requests that name the slot."""
    one_best: int
    """Of them, those whose 1-best hypothesis heard the said value."""
    belief_top: int
    """Of them, those whose belief after the opening has the said value strictly on top."""


@dataclass(frozen=True, slots=True)
class OpeningScores:
    """Per slot and over every slot said (``"all"``): `SlotScore`, and the channel used."""

    slots: Mapping[str, SlotScore]
    channel: str
    """How the channel the belief heard through is described (start-up wording)."""

    def rate(self, slot: str, field: str) -> float | None:
        """The share of `field` (``one_best``, ``belief_top``) among the said (None: none)."""
        s = self.slots[slot]
        return getattr(s, field) / s.said if s.said else None

    def to_json(self) -> dict[str, Any]:
        """speech-eval's JSON fields (docs/commands.md)."""
        keys = [*SLOTS, "all"]
        return {
            "belief_top_accuracy": {k: self.rate(k, "belief_top") for k in keys},
            "opening_slot_accuracy": {k: self.rate(k, "one_best") for k in keys},
            "opening_slots": {k: self.slots[k].said for k in keys},
            "belief_channel": self.channel,
        }

    def table_rows(self) -> list[str]:
        """Rows for speech-eval's Markdown table."""
        def pct(x: float | None) -> str:
            return "-" if x is None else f"{100 * x:.1f}%"

        return [f"| opening {k}: 1-best / belief top | {self.slots[k].said} "
                f"| {pct(self.rate(k, 'one_best'))} / {pct(self.rate(k, 'belief_top'))} |"
                for k in (*SLOTS, "all")]


def score_openings(openings: Iterable[tuple[Mapping[str, str], Observation]],
                   prior: FloatArray, values: Sequence[Sequence[str]], value_index: IntArray,
                   params: ObservationParams, channel: str) -> OpeningScores:
    """Score every opening request (its said slots, its observation); see the module doc."""
    said = dict.fromkeys(SLOTS, 0)
    best = dict.fromkeys(SLOTS, 0)
    top = dict.fromkeys(SLOTS, 0)
    for truth, obs in openings:
        b = opening_belief(prior, values, value_index, params, obs)
        for k, slot in enumerate(SLOTS):
            if slot not in truth:
                continue
            said[slot] += 1
            heard = obs.slots.get(slot) if obs.kind is ObservationKind.VALUES else None
            best[slot] += heard == truth[slot]
            marginal = np.bincount(value_index[:, k], weights=b, minlength=len(values[k]))
            want = list(values[k]).index(truth[slot])
            rest = np.delete(marginal, want)
            top[slot] += bool(rest.size == 0 or marginal[want] > rest.max() + TIE)
    scores = {s: SlotScore(said[s], best[s], top[s]) for s in SLOTS}
    scores["all"] = SlotScore(sum(said.values()), sum(best.values()), sum(top.values()))
    return OpeningScores(scores, channel)

"""What the person's answer to "Here is ... Is that right?" says, on the channel that heard it.

Every answer, typed or spoken, is one `speech.protocols.Observation` and is judged by one rule
against the channel the dialog plans on (`ObservationParams`: the typed channel, or the speech
channel a calibration measured). The chance that the delivery is right, given what was heard:

* YES with confidence ``c``: ``a``, the confirmation channel's accuracy at that confidence
  (`ObservationParams.confirm_accuracy_at`);
* NO: ``1 - a``;
* VALUES, another value of the confirmed slot ("no, a coffee" after a coke): ``1 - v``, with
  ``v`` the value channel's accuracy for the slot at that confidence
  (`ObservationParams.accuracy_of`): the person named something else unless the value was
  misheard;
* UNKNOWN (nothing usable: silence, a rejected hypothesis, a contradiction): no evidence.

Above one half the delivery is right, below it is wrong, at one half (or UNKNOWN) the answer is
unclear and the question is worth asking again. The prior is one half on purpose, not the
dialog's belief in the served request: the dialog already spent that belief on deciding to
serve, and the person, who holds the item, is the one who knows; a "no" is believed exactly as
far as the channel's measured accuracy says a heard "no" is a said one.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from assistant.dialog.pomdp import ObservationParams
from speech.protocols import Observation, ObservationKind


class Verdict(enum.Enum):
    """What an answer to the final confirmation decides."""

    RIGHT = "right"
    """The delivery is what the person wanted."""
    WRONG = "wrong"
    """It is not: go back and ask again (or end unfulfilled after the second dialog)."""
    UNCLEAR = "unclear"
    """Nothing usable was heard: ask again."""


@dataclass(frozen=True, slots=True)
class Judgement:
    """One answer judged: the verdict and the chance behind it."""

    verdict: Verdict
    p_right: float | None
    """P(the delivery is right | what was heard), in [0, 1]; None when nothing usable was."""


def judge(observation: Observation, channel: ObservationParams, slot: str = "item"
          ) -> Judgement:
    """Judge one answer to "Is that right?" (module docstring).

    Args:
        observation: The answer, under the confirmation of `slot`'s served value.
        channel: The channel that heard it (typed, or the measured speech channel).
        slot: The slot the confirmation named.

    Returns:
        The verdict and P(right); UNCLEAR with None for UNKNOWN.
    """
    kind = observation.kind
    if kind is ObservationKind.UNKNOWN:
        return Judgement(Verdict.UNCLEAR, None)
    confidence = observation.confidence
    if kind is ObservationKind.VALUES:
        p = 1.0 - channel.accuracy_of(slot, confidence)
    else:
        accuracy = channel.confirm_accuracy_at(confidence)
        p = accuracy if kind is ObservationKind.YES else 1.0 - accuracy
    if p > 0.5:
        return Judgement(Verdict.RIGHT, p)
    if p < 0.5:
        return Judgement(Verdict.WRONG, p)
    return Judgement(Verdict.UNCLEAR, p)

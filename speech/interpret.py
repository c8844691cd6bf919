"""From words (typed text or a recogniser's hypothesis) to the dialog's typed observation."""

from __future__ import annotations

from types import MappingProxyType

from speech.phrases import PhraseIndex, yes_no
from speech.protocols import Expectation, Observation, ObservationKind, PromptKind


def interpret(text: str, expect: Expectation, index: PhraseIndex,
              confidence: float = 1.0) -> Observation:
    """Map words onto an observation under what the robot just asked.

    * REQUEST: VALUES with every slot named (UNKNOWN when none is).
    * ASK_SLOT: VALUES with every slot named, the one asked about and any other (a whole
      request "a coke for bob to office two" after "Which room should I deliver it to?"
      names all three); UNKNOWN when none is.
    * CONFIRM: YES / NO for yes or no forms; the confirmed value itself counts as YES (with a no
      form as NO); another value of the slot is VALUES of it (a correction, "no, coffee").
      Contradictions ("yes no", "yes coffee" about coke) are UNKNOWN.

    Args:
        text: Typed text or a hypothesis; any words (unknown ones are ignored).
        expect: The question just asked.
        index: The vocabulary's phrase index.
        confidence: Confidence to attach to a usable observation, clipped to [0, 1].

    Returns:
        The observation; never raises for any text.
    """
    conf = min(1.0, max(0.0, float(confidence)))
    slots = index.parse(text)
    slot = expect.slot
    if expect.kind is PromptKind.REQUEST or (expect.kind is PromptKind.ASK_SLOT
                                             and slot is not None):
        if not slots:
            return Observation.unknown()
        return Observation(ObservationKind.VALUES, MappingProxyType(slots), conf)
    if slot is None:
        return Observation.unknown()
    value = slots.get(slot)
    answer = yes_no(text)
    if value is None:
        if answer is None:
            return Observation.unknown()
        kind = ObservationKind.YES if answer else ObservationKind.NO
        return Observation(kind, MappingProxyType({}), conf)
    if value == expect.value:
        kind = ObservationKind.NO if answer is False else ObservationKind.YES
        return Observation(kind, MappingProxyType({}), conf)
    if answer is True:
        return Observation.unknown()
    return Observation(ObservationKind.VALUES, MappingProxyType({slot: value}), conf)

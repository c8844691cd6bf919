"""The rule that judges an answer to "Here is ... Is that right?" on the channel that heard it."""

from __future__ import annotations

from types import MappingProxyType

import pytest
from hypothesis import given
from hypothesis import strategies as st

from assistant.delivery.confirmation import Verdict, judge
from assistant.dialog.calibrated import params_from
from assistant.dialog.pomdp import TYPED, ObservationParams
from speech.calibration import shipped
from speech.protocols import Expectation, Observation, ObservationKind, PromptKind, Vocabulary
from speech.text_recognizer import TextRecognizer

VOCAB = Vocabulary(("coke", "coffee"), ("room1", "room2"), ("bob",))
FINAL = Expectation(PromptKind.CONFIRM, slot="item", value="coke")
"""What the final confirmation of a coke expects (`assistant.runtime.listeners`)."""


def typed(text: str) -> Observation:
    return TextRecognizer(VOCAB).recognize(text, FINAL).observation


def heard(kind: ObservationKind, confidence: float) -> Observation:
    slots = {"item": "coffee"} if kind is ObservationKind.VALUES else {}
    return Observation(kind, MappingProxyType(slots), confidence)


@pytest.mark.parametrize(("text", "verdict"), [
    ("yes", Verdict.RIGHT), ("coke", Verdict.RIGHT), ("no", Verdict.WRONG),
    ("nope", Verdict.WRONG), ("wrong", Verdict.WRONG), ("no a coffee", Verdict.WRONG),
    ("coffee", Verdict.WRONG), ("what", Verdict.UNCLEAR), ("yes no", Verdict.UNCLEAR)])
def test_typed_answers_on_the_typed_channel(text: str, verdict: Verdict) -> None:
    assert judge(typed(text), TYPED).verdict is verdict


def test_a_spoken_no_is_as_decisive_as_the_measured_confirm_accuracy() -> None:
    calibration = shipped("pocketsphinx")
    assert calibration is not None
    channel = params_from(calibration)
    # a middling confidence, as a "no" over 10 dB of noise gets from pocketsphinx
    j = judge(heard(ObservationKind.NO, 0.6), channel)
    assert j.verdict is Verdict.WRONG
    assert j.p_right == pytest.approx(1 - channel.confirm_accuracy_at(0.6))
    assert judge(heard(ObservationKind.NO, 0.6), channel).verdict is judge(typed("no"),
                                                                           TYPED).verdict
    assert judge(heard(ObservationKind.VALUES, 0.6), channel).verdict is Verdict.WRONG
    assert judge(Observation.unknown(), channel) == judge(typed("what"), TYPED)


def test_a_no_at_a_confidence_the_channel_hears_wrongly_is_not_believed() -> None:
    # A measured bin where most heard yes/noes were the opposite of what was said.
    channel = ObservationParams(confirm_accuracy=0.9, confirm_bins=((0.0, 0.5, 0.3),
                                                                    (0.5, 1.0, 0.95)))
    assert judge(heard(ObservationKind.NO, 0.2), channel).verdict is Verdict.RIGHT
    assert judge(heard(ObservationKind.NO, 0.9), channel).verdict is Verdict.WRONG
    chance = ObservationParams(confirm_accuracy=0.5)
    assert judge(heard(ObservationKind.NO, 0.9), chance).verdict is Verdict.UNCLEAR


@given(accuracy=st.floats(0.0, 1.0), confidence=st.floats(0.0, 1.0))
def test_yes_and_no_at_one_confidence_are_mirror_images(accuracy: float,
                                                        confidence: float) -> None:
    channel = ObservationParams(confirm_accuracy=accuracy)
    yes = judge(heard(ObservationKind.YES, confidence), channel)
    no = judge(heard(ObservationKind.NO, confidence), channel)
    assert yes.p_right is not None and no.p_right is not None
    assert yes.p_right + no.p_right == pytest.approx(1.0)
    mirror = {Verdict.RIGHT: Verdict.WRONG, Verdict.WRONG: Verdict.RIGHT,
              Verdict.UNCLEAR: Verdict.UNCLEAR}
    assert no.verdict is mirror[yes.verdict]

"""The truthful typed person of the runtime tests and benchmarks."""

from __future__ import annotations

from assistant.dialog.actions import GREETING, confirm_text, truthful_typed_answer
from speech.phrases import PhraseIndex
from tests.fixtures.audio import VOCAB

INDEX = PhraseIndex.build(VOCAB)
TRUTH = {"item": "coke", "room": "room2", "person": "bob"}


def test_general_questions_get_the_true_value() -> None:
    assert truthful_typed_answer("Which room should I deliver it to?", TRUTH, INDEX) == "room two"
    assert truthful_typed_answer("Who is it for?", TRUTH, INDEX) == "bob"


def test_confirmations_are_answered_by_the_truth() -> None:
    assert truthful_typed_answer(confirm_text("item", "coke"), TRUTH, INDEX) == "yes"
    assert truthful_typed_answer(confirm_text("room", "room5"), TRUTH, INDEX) == "no"
    assert truthful_typed_answer(confirm_text("person", "john"), TRUTH, INDEX) == "no"
    assert truthful_typed_answer("Here is a coke for Bob in room two. Is that right?", TRUTH,
                                 INDEX) == "yes"
    assert truthful_typed_answer(GREETING, TRUTH, INDEX) == "no"  # names nothing

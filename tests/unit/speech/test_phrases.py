import pytest

from speech.phrases import (
    PhraseIndex,
    item_phrase,
    normalise,
    number_words,
    request_sentence,
    say,
    spoken_forms,
    yes_no,
)
from speech.protocols import Vocabulary

VOCAB = Vocabulary(items=("coke", "coffee", "soda"), rooms=tuple(f"room{i}" for i in range(1, 6)),
                   persons=("john", "bob"))


@pytest.mark.parametrize(("n", "words"), [(0, "zero"), (2, "two"), (12, "twelve"), (20, "twenty"),
                                          (42, "forty two"), (105, "one hundred five")])
def test_number_words(n: int, words: str) -> None:
    assert number_words(n) == words


def test_normalise_splits_digits_and_drops_punctuation() -> None:
    assert normalise("A Coke, for Bob -> office2!") == "a coke for bob office two"
    assert normalise("room 3") == "room three"
    assert normalise("") == ""
    assert normalise("  ?!  ") == ""


def test_spoken_forms_of_rooms_items_persons() -> None:
    assert spoken_forms("room", "room2") == ("room two", "office two")
    assert spoken_forms("room", "office3") == ("office three", "room three")
    assert spoken_forms("room", "lab") == ("lab",)
    assert spoken_forms("item", "hot_chocolate") == ("hot chocolate",)
    assert say("person", "bob") == "bob"
    assert item_phrase("apple") == "an apple"
    with pytest.raises(ValueError, match="unknown slot"):
        spoken_forms("colour", "red")


@pytest.mark.parametrize("template", range(4))
def test_request_sentences_parse_back(template: int) -> None:
    index = PhraseIndex.build(VOCAB)
    for item in VOCAB.items:
        for room in VOCAB.rooms:
            for person in VOCAB.persons:
                text = request_sentence(item, room, person, template)
                assert index.parse(text) == {"item": item, "room": room, "person": person}, text


def test_partial_and_contradicting_requests() -> None:
    index = PhraseIndex.build(VOCAB)
    assert request_sentence("coke", "room2", "bob") == "a coke for bob to room two"
    assert index.parse("bring coffee to room three for john") == {
        "item": "coffee", "room": "room3", "person": "john"}
    assert index.parse("coke or coffee for bob") == {"person": "bob"}
    assert index.parse("coke and coke") == {"item": "coke"}
    assert index.parse("what is the weather like") == {}


def test_new_symbol_needs_no_code() -> None:
    vocab = Vocabulary(items=("tea",), rooms=("room12", "kitchen"), persons=("dana",))
    index = PhraseIndex.build(vocab)
    assert index.parse("tea for dana to office twelve") == {
        "item": "tea", "room": "room12", "person": "dana"}
    assert index.parse("the kitchen") == {"room": "kitchen"}


def test_yes_no() -> None:
    assert yes_no("yes") is True
    assert yes_no("Yes, that is right.") is True
    assert yes_no("nope") is False
    assert yes_no("that is incorrect") is False
    assert yes_no("yes no") is None
    assert yes_no("hello") is None

import pytest

from speech.grammar import all_words, build_grammar, expectations, takes_whole_answers
from speech.phrases import PhraseIndex
from speech.protocols import Expectation, PromptKind, Vocabulary
from tests.fixtures.audio import VOCAB

REQUEST = Expectation(PromptKind.REQUEST)


def test_every_phrase_parses_to_values_of_the_vocabulary() -> None:
    index = PhraseIndex.build(VOCAB)
    for expect in expectations(VOCAB):
        g = build_grammar(expect, VOCAB)
        assert g.phrases and "public <utterance>" in g.jsgf
        for phrase in g.phrases:
            assert set(phrase.split()) <= g.words
            for slot, value in index.parse(phrase).items():
                assert value in VOCAB.values(slot)


def test_request_grammar_has_the_paper_sentence() -> None:
    g = build_grammar(REQUEST, VOCAB)
    assert "a coke for bob to office two" in g.phrases
    assert "bring a coffee to room three for john" in g.phrases
    assert "coke" in g.phrases and "office two" in g.phrases


def test_slot_and_confirm_grammars() -> None:
    item = build_grammar(Expectation(PromptKind.ASK_SLOT, slot="item"), VOCAB)
    assert {"a coke", "i want coke", "coke please"} <= set(item.phrases)
    confirm = build_grammar(Expectation(PromptKind.CONFIRM, slot="room", value="room2"), VOCAB)
    assert {"yes", "no", "office two", "no room three"} <= set(confirm.phrases)
    assert "<yes>" in confirm.jsgf


@pytest.mark.parametrize("slot", ["item", "room", "person"])
def test_a_slot_question_also_takes_the_whole_request(slot: str) -> None:
    ask = build_grammar(Expectation(PromptKind.ASK_SLOT, slot=slot), VOCAB)
    assert {"a coke for bob to office two", "bring a soda to room three for john",
            "for bob to room two", "a coffee to office five"} <= set(ask.phrases)
    assert "public <utterance> = <answer> | <whole>;" in ask.jsgf
    # a lone value of another slot is not an answer (too easily misheard for the asked one)
    others = {"item": "coke", "room": "office two", "person": "bob"}
    assert not {v for s, v in others.items() if s != slot} & set(ask.phrases)
    confirm = build_grammar(Expectation(PromptKind.CONFIRM, slot=slot,
                                        value=VOCAB.values(slot)[0]), VOCAB)
    assert "a coke for bob to office two" not in confirm.phrases
    assert "<whole>" not in confirm.jsgf


def test_a_new_person_and_room_reach_every_grammar() -> None:
    bigger = Vocabulary(VOCAB.items, (*VOCAB.rooms, "room12"), (*VOCAB.persons, "dana"))
    assert {"dana", "twelve"} <= all_words(bigger)
    assert "dana" not in all_words(VOCAB)
    req = build_grammar(REQUEST, bigger)
    assert "a coke for dana to office twelve" in req.phrases
    assert "dana" in req.jsgf and "office twelve" in req.jsgf
    person = build_grammar(Expectation(PromptKind.ASK_SLOT, slot="person"), bigger)
    assert "dana" in person.phrases


@pytest.mark.parametrize("expect", [Expectation(PromptKind.ASK_SLOT),
                                    Expectation(PromptKind.CONFIRM, slot="colour")])
def test_bad_expectations(expect: Expectation) -> None:
    with pytest.raises(ValueError, match="needs a slot"):
        build_grammar(expect, VOCAB)


def test_a_large_vocabulary_takes_bare_answers_only() -> None:
    big = Vocabulary(items=VOCAB.items, rooms=tuple(f"room{i}" for i in range(1, 31)),
                     persons=tuple(f"p{i}" for i in range(50)))
    assert takes_whole_answers(VOCAB) and not takes_whole_answers(big)
    ask = build_grammar(Expectation(PromptKind.ASK_SLOT, slot="person"), big)
    assert "public <utterance> = <answer>;" in ask.jsgf
    assert not any(" for " in p and " to " in p for p in ask.phrases)

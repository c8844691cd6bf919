from hypothesis import given, settings
from hypothesis import strategies as st

from speech.phrases import PhraseIndex, request_sentence
from speech.protocols import SLOTS, Expectation, ObservationKind, PromptKind, Vocabulary
from speech.text_recognizer import TextRecognizer
from tests.fixtures.audio import VOCAB

EXPECTS = [Expectation(PromptKind.REQUEST)] + [
    Expectation(k, s, v) for s in SLOTS for k, v in
    ((PromptKind.ASK_SLOT, None), (PromptKind.CONFIRM, VOCAB.values(s)[0]))]
REC = TextRecognizer(VOCAB)


@given(st.text(max_size=80), st.sampled_from(EXPECTS))
@settings(max_examples=300, deadline=None)
def test_any_text_gives_a_valid_observation(text: str, expect: Expectation) -> None:
    r = REC.recognize(text, expect)
    obs = r.observation
    assert 0.0 <= obs.confidence <= 1.0
    assert all(v in VOCAB.values(s) for s, v in obs.slots.items())
    if obs.kind is not ObservationKind.VALUES:
        assert not obs.slots
    if obs.kind is ObservationKind.VALUES and expect.kind is not PromptKind.CONFIRM:
        assert obs.slots  # every slot named, the asked one or others; none named is UNKNOWN


names = st.text(alphabet="abcdefghijklmnopqrstuvwxyz", min_size=3, max_size=8)


@given(st.lists(names, min_size=1, max_size=4, unique=True),
       st.lists(st.integers(1, 99), min_size=1, max_size=4, unique=True),
       st.lists(names, min_size=1, max_size=4, unique=True), st.integers(0, 7))
@settings(max_examples=200, deadline=None)
def test_request_sentences_round_trip(items: list[str], rooms: list[int], persons: list[str],
                                      template: int) -> None:
    vocab = Vocabulary(tuple(f"x{i}" for i in items), tuple(f"room{n}" for n in rooms),
                       tuple(f"p{p}" for p in persons))
    index = PhraseIndex.build(vocab)
    item, room, person = vocab.items[0], vocab.rooms[-1], vocab.persons[0]
    text = request_sentence(item, room, person, template, noun=template)
    assert index.parse(text) == {"item": item, "room": room, "person": person}

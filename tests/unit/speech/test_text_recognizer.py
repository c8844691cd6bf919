import pytest

from speech.protocols import (
    Audio,
    Expectation,
    ObservationKind,
    PromptKind,
    Recognizer,
    Vocabulary,
)
from speech.text_recognizer import TextRecognizer

VOCAB = Vocabulary(items=("coke", "coffee", "soda"), rooms=tuple(f"room{i}" for i in range(1, 6)),
                   persons=("john", "bob"))
REQUEST = Expectation(PromptKind.REQUEST)


@pytest.fixture
def rec() -> TextRecognizer:
    return TextRecognizer(VOCAB)


def test_is_a_recognizer(rec: TextRecognizer) -> None:
    assert isinstance(rec, Recognizer)
    assert rec.name == "text"


def test_request_values(rec: TextRecognizer) -> None:
    r = rec.recognize("a coke for Bob to office2", REQUEST)
    assert r.observation.kind is ObservationKind.VALUES
    assert dict(r.observation.slots) == {"item": "coke", "person": "bob", "room": "room2"}
    assert r.backend == "text"
    assert r.text == "a coke for Bob to office2"
    partial = rec.recognize("I need coffee", REQUEST).observation
    assert dict(partial.slots) == {"item": "coffee"}


@pytest.mark.parametrize("text", ["", "   ", "what a lovely day", "!!!", "\x00\n", "yes"])
def test_request_unknown(rec: TextRecognizer, text: str) -> None:
    r = rec.recognize(text, REQUEST)
    assert r.observation.kind is ObservationKind.UNKNOWN
    assert r.observation.confidence == 0.0
    assert r.error is None


def test_ask_slot(rec: TextRecognizer) -> None:
    ask_room = Expectation(PromptKind.ASK_SLOT, slot="room")
    obs = rec.recognize("office three please", ask_room).observation
    assert obs.kind is ObservationKind.VALUES and dict(obs.slots) == {"room": "room3"}
    # every slot named is reported, the asked one and the others
    obs = rec.recognize("coke to room 3", ask_room).observation
    assert dict(obs.slots) == {"item": "coke", "room": "room3"}
    obs = rec.recognize("a coke for bob to office two", ask_room).observation
    assert dict(obs.slots) == {"item": "coke", "room": "room2", "person": "bob"}
    assert dict(rec.recognize("coke", ask_room).observation.slots) == {"item": "coke"}
    assert rec.recognize("the weather", ask_room).observation.kind is ObservationKind.UNKNOWN


@pytest.mark.parametrize(
    ("text", "kind", "slots"),
    [
        ("yes", ObservationKind.YES, {}),
        ("yeah sure", ObservationKind.YES, {}),
        ("no", ObservationKind.NO, {}),
        ("nope, that is wrong", ObservationKind.NO, {}),
        ("coke", ObservationKind.YES, {}),
        ("yes a coke", ObservationKind.YES, {}),
        ("not coke no", ObservationKind.NO, {}),
        ("coffee", ObservationKind.VALUES, {"item": "coffee"}),
        ("no, coffee", ObservationKind.VALUES, {"item": "coffee"}),
        ("yes coffee", ObservationKind.UNKNOWN, {}),
        ("yes no", ObservationKind.UNKNOWN, {}),
        ("maybe", ObservationKind.UNKNOWN, {}),
        ("", ObservationKind.UNKNOWN, {}),
    ],
)
def test_confirm(rec: TextRecognizer, text: str, kind: ObservationKind, slots: dict) -> None:
    expect = Expectation(PromptKind.CONFIRM, slot="item", value="coke")
    obs = rec.recognize(text, expect).observation
    assert obs.kind is kind, text
    assert dict(obs.slots) == slots


def test_non_text_is_unknown_with_error(rec: TextRecognizer) -> None:
    import numpy as np

    r = rec.recognize(Audio(np.zeros(10, np.int16), 16000), REQUEST)
    assert r.observation.kind is ObservationKind.UNKNOWN
    assert r.error and "string" in r.error
    r = rec.recognize(None, REQUEST)  # type: ignore[arg-type]
    assert r.observation.kind is ObservationKind.UNKNOWN and r.error


def test_malformed_expectation_is_unknown(rec: TextRecognizer) -> None:
    obs = rec.recognize("coke", Expectation(PromptKind.ASK_SLOT)).observation
    assert obs.kind is ObservationKind.UNKNOWN

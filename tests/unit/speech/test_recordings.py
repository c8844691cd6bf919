from pathlib import Path

import numpy as np
import pytest

from bus.errors import BadInputError
from speech.protocols import Expectation, PromptKind
from speech.recordings import RecordingSet, expected_text, recording_texts
from tests.fixtures.audio import VOCAB


def make_folder(tmp_path: Path, names: list[str]) -> Path:
    for n in names:
        (tmp_path / n).write_bytes(b"")  # the file names are all RecordingSet reads
    return tmp_path


def test_expected_text_from_names() -> None:
    assert expected_text(Path("A coke for Bob to office2.wav")) == "a coke for bob to office two"
    assert expected_text(Path("yes__en-gb.wav")) == "yes"
    assert expected_text(Path("oov_weather.wav")) == ""


def test_answers_follow_the_true_request(tmp_path: Path) -> None:
    d = make_folder(tmp_path, ["a coke for bob to office two.wav", "coke.wav", "coke__b.wav",
                               "office two.wav", "bob.wav", "yes.wav", "no.wav", "oov_joke.wav"])
    rs = RecordingSet.load(d, VOCAB)
    truth = {"item": "coke", "room": "room2", "person": "bob"}
    assert rs.answer(Expectation(PromptKind.REQUEST), truth).name.startswith("a coke for bob")
    assert rs.answer(Expectation(PromptKind.ASK_SLOT, "room"), truth).name == "office two.wav"
    assert rs.answer(Expectation(PromptKind.ASK_SLOT, "person"), truth).name == "bob.wav"
    yes = rs.answer(Expectation(PromptKind.CONFIRM, "item", "coke"), truth)
    no = rs.answer(Expectation(PromptKind.CONFIRM, "item", "soda"), truth)
    assert (yes.name, no.name) == ("yes.wav", "no.wav")
    rng = np.random.default_rng(0)
    picks = {rs.value("item", "coke", rng).name for _ in range(20)}
    assert picks == {"coke.wav", "coke__b.wav"}
    assert rs.oov().name == "oov_joke.wav"


def test_missing_recordings_are_named(tmp_path: Path) -> None:
    rs = RecordingSet.load(make_folder(tmp_path, ["yes.wav"]), VOCAB)
    with pytest.raises(BadInputError, match="no recording of item=soda"):
        rs.value("item", "soda")
    with pytest.raises(BadInputError, match="no recording of no"):
        rs.yes_no(False)
    with pytest.raises(BadInputError, match="does not exist"):
        RecordingSet.load(tmp_path / "nope", VOCAB)
    (tmp_path / "empty").mkdir()
    with pytest.raises(BadInputError, match=r"no \.wav"):
        RecordingSet.load(tmp_path / "empty", VOCAB)


def test_recording_texts_cover_the_vocabulary() -> None:
    texts = recording_texts(VOCAB)
    assert len([t for t in texts if " for " in t]) == 30
    assert {"coke", "room one", "john", "yes", "no"} <= set(texts)


def test_a_sample_of_requests_names_every_value_and_is_seeded() -> None:
    import numpy as np

    from speech.protocols import Vocabulary
    from speech.recordings import sample_requests

    v = Vocabulary(items=("coke", "tea", "water"), rooms=tuple(f"room{i}" for i in range(1, 31)),
                   persons=tuple(f"p{c}" for c in "abcdefghijklmnopqrst"))
    few = sample_requests(v, 40, np.random.default_rng(1))
    assert len(few) == len(set(few)) == 40
    for k, values in enumerate((v.items, v.rooms, v.persons)):
        assert {r[k] for r in few} == set(values)
    assert few == sample_requests(v, 40, np.random.default_rng(1))
    small = Vocabulary(items=("coke",), rooms=("room1", "room2"), persons=("bob",))
    assert sample_requests(small, 40, np.random.default_rng(1)) == [
        ("coke", "room1", "bob"), ("coke", "room2", "bob")]


def test_has_request_says_which_requests_a_sampled_folder_can_say(tmp_path) -> None:
    from speech.protocols import Vocabulary
    from speech.recordings import RecordingSet

    for name in ("a coke for bob to room two.wav", "coke.wav", "yes.wav"):
        (tmp_path / name).write_bytes(b"")
    v = Vocabulary(items=("coke",), rooms=("room1", "room2"), persons=("bob",))
    recs = RecordingSet.load(tmp_path, v)
    assert recs.has_request({"item": "coke", "room": "room2", "person": "bob"})
    assert not recs.has_request({"item": "coke", "room": "room1", "person": "bob"})


def test_recorded_requests_is_the_set_has_request_answers(tmp_path) -> None:
    from speech.protocols import SLOTS, Vocabulary
    from speech.recordings import RecordingSet

    for name in ("a coke for bob to room two.wav", "coke.wav", "yes.wav", "oov_x.wav"):
        (tmp_path / name).write_bytes(b"")
    v = Vocabulary(items=("coke",), rooms=("room1", "room2"), persons=("bob",))
    recs = RecordingSet.load(tmp_path, v)
    assert recs.recorded_requests() == {("coke", "room2", "bob")}
    for r in (("coke", "room1", "bob"), ("coke", "room2", "bob")):
        assert (r in recs.recorded_requests()) == recs.has_request(
            dict(zip(SLOTS, r, strict=True)))

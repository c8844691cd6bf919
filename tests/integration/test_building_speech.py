"""Speech in the building: real pocketsphinx on espeak-ng audio hears its 50 names.

Five of the names (farid, priya, yusuf, zainab, aoife) are not in pocketsphinx's dictionary; the
recogniser pronounces them with espeak-ng (`speech.pronounce`).
"""

from __future__ import annotations

from pathlib import Path

import pytest

import sim_world
from assistant.cli import main
from reasoning.kb import KnowledgeBase
from sim_world.office_map import load_map
from speech.protocols import Expectation, ObservationKind, PromptKind, Vocabulary
from tests.fixtures.audio import HAVE_ESPEAK, Speaker

pytestmark = pytest.mark.skipif(not HAVE_ESPEAK, reason="espeak-ng not installed")

ROOT = Path(__file__).resolve().parents[2]
BUILDING = Path(sim_world.__file__).resolve().parent / "maps" / "building.toml"
PEOPLE = ROOT / "examples" / "building-people.lp"
ASK_PERSON = Expectation(PromptKind.ASK_SLOT, slot="person")
ASK_ROOM = Expectation(PromptKind.ASK_SLOT, slot="room")


@pytest.fixture(scope="module")
def vocabulary() -> Vocabulary:
    return KnowledgeBase.load(load_map(BUILDING), [PEOPLE]).vocabulary


@pytest.fixture(scope="module")
def speaker(tmp_path_factory: pytest.TempPathFactory) -> Speaker:
    return Speaker(tmp_path_factory.mktemp("building_clips"))


def test_pocketsphinx_pronounces_the_names_its_dictionary_lacks(vocabulary: Vocabulary
                                                                 ) -> None:
    from speech.pocketsphinx_backend import PocketsphinxRecognizer

    rec = PocketsphinxRecognizer(vocabulary)
    assert set(rec.pronounced) == {"farid", "priya", "yusuf", "zainab", "aoife"}
    assert rec.pronounced["zainab"] == "Z EY N AE B"


@pytest.mark.parametrize(("text", "expect", "slots"), [
    ("zainab", ASK_PERSON, {"person": "zainab"}),
    ("farid", ASK_PERSON, {"person": "farid"}),
    ("it is for priya", ASK_PERSON, {"person": "priya"}),
    ("aoife", ASK_PERSON, {"person": "aoife"}),
    ("yusuf", ASK_PERSON, {"person": "yusuf"}),
    ("room twenty seven", ASK_ROOM, {"room": "room27"}),
    ("to office fourteen", ASK_ROOM, {"room": "room14"}),
])
def test_the_recogniser_hears_building_names(vocabulary: Vocabulary, speaker: Speaker,
                                             text: str, expect: Expectation,
                                             slots: dict[str, str]) -> None:
    from speech.pocketsphinx_backend import PocketsphinxRecognizer

    rec = PocketsphinxRecognizer(vocabulary).recognize(speaker.audio(text), expect)
    assert rec.observation.kind is ObservationKind.VALUES, rec
    assert dict(rec.observation.slots) == slots, rec.text


def test_without_espeak_pronunciations_the_missing_names_are_named(vocabulary: Vocabulary
                                                                    ) -> None:
    from bus.errors import ConfigError
    from speech.pocketsphinx_backend import PocketsphinxRecognizer, PocketsphinxSettings

    with pytest.raises(ConfigError, match="'aoife', 'farid', 'priya', 'yusuf', 'zainab'"):
        PocketsphinxRecognizer(vocabulary, PocketsphinxSettings(pronounce_missing=False))


def test_make_recordings_on_the_building_names_everyone(tmp_path: Path) -> None:
    folder = tmp_path / "recs"
    assert main(["speech-eval", str(folder), "--make-recordings", "--voices", "en-us",
                 "--requests", "50", "--map", str(BUILDING), "--kb", str(PEOPLE),
                 "--state-dir", str(tmp_path / "state")]) == 0
    names = {p.stem for p in folder.glob("*.wav")}
    requests = [n for n in names if " for " in n]
    assert len(requests) == 50  # a sample of the 7,500, not all of them
    for person in ("zainab", "aoife", "john"):
        assert person in names  # one file per value
        assert any(f"for {person} " in n for n in requests)  # and in some request sentence
    assert {"room thirty", "water", "yes", "no"} <= names


def test_run_audio_on_a_sampled_folder_wants_only_recorded_requests(tmp_path: Path,
                                                                    capsys: pytest.CaptureFixture
                                                                    [str]) -> None:
    folder = tmp_path / "recs"
    folder.mkdir()
    for name in ("a coke for bob to room two.wav", "coke.wav", "room two.wav", "bob.wav",
                 "yes.wav", "no.wav"):
        (folder / name).write_bytes(b"")  # only the names matter before a file is played
    argv = ["run", "--audio", str(folder), "--sim", "grid", "--no-learn", "--tts", "none",
            "--asr", "pocketsphinx", "--state-dir", str(tmp_path / "state")]
    assert main([*argv, "--truth", "item=coke,room=room3,person=john"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "has no recording of that request" in err[0]

"""Conformance suite every Synthesizer passes: pyttsx3 (espeak-ng) and `--tts none`.

`speech.protocols.Synthesizer`: `to_file` writes the utterance as a WAV file that the speech
side reads back (mono 16-bit PCM; speech in it for a back end that makes sound, no samples for
the silent one; empty text gives a valid WAV with no samples), replacing what was there; `speak`
returns once the utterance has been played. pyttsx3 plays through a player command that copies
the file it is given, so the suite needs no sound device and can check what was played.
"""

from __future__ import annotations

import wave
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from speech.audio import read_wav
from speech.protocols import Synthesizer
from speech.pyttsx3_backend import Pyttsx3Synthesizer
from speech.synthesis import SilentSynthesizer
from speech.vad import find_utterance
from tests.fixtures.audio import HAVE_ESPEAK

TEXT = "Which item is it?"


@dataclass
class Case:
    synth: Synthesizer
    audible: bool
    """The back end makes sound (its files hold speech)."""
    played: Path | None
    """Where the player command copies what `speak` plays (audible back ends)."""


def _silent(tmp: Path) -> Iterator[Case]:
    yield Case(SilentSynthesizer(), audible=False, played=None)


def _pyttsx3(tmp: Path) -> Iterator[Case]:
    if not HAVE_ESPEAK:
        pytest.skip("espeak-ng not installed")
    played = tmp / "played.wav"
    synth = Pyttsx3Synthesizer(voice="en-us", rate=170,
                               player=["sh", "-c", f'cp "$0" "{played}"'])
    yield Case(synth, audible=True, played=played)
    synth.close()


@pytest.fixture(scope="module", params=[pytest.param(_silent, id="none"),
                                        pytest.param(_pyttsx3, id="pyttsx3")])
def case(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
         ) -> Iterator[Case]:
    yield from request.param(tmp_path_factory.mktemp("synth"))


def _frames(path: Path) -> tuple[int, int, int]:
    """(channels, sample width in bytes, frames) of a WAV file."""
    with wave.open(str(path)) as w:
        assert w.getframerate() > 0
        return w.getnchannels(), w.getsampwidth(), w.getnframes()


def _has_speech(path: Path) -> bool:
    audio = read_wav(path)
    return find_utterance(audio.samples, audio.sample_rate) is not None


def test_it_is_a_named_synthesizer(case: Case) -> None:
    assert isinstance(case.synth, Synthesizer)
    assert isinstance(case.synth.name, str) and case.synth.name


def test_to_file_writes_a_readable_wav_of_the_utterance(case: Case, tmp_path: Path) -> None:
    path = tmp_path / "prompt.wav"
    case.synth.to_file(TEXT, str(path))
    channels, width, frames = _frames(path)
    assert (channels, width) == (1, 2)
    if case.audible:
        assert frames > 0 and _has_speech(path)
    else:
        assert frames == 0


def test_to_file_of_empty_text_is_a_wav_with_no_samples(case: Case, tmp_path: Path) -> None:
    for i, text in enumerate(("", "   ")):
        path = tmp_path / f"empty{i}.wav"
        case.synth.to_file(text, str(path))
        assert _frames(path) == (1, 2, 0)


def test_to_file_replaces_what_was_there(case: Case, tmp_path: Path) -> None:
    path = tmp_path / "old.wav"
    path.write_bytes(b"not a wav file")
    case.synth.to_file(TEXT, str(path))
    assert _frames(path)[:2] == (1, 2)


def test_speak_returns_once_the_utterance_was_played(case: Case) -> None:
    assert case.synth.speak(TEXT) is None
    if case.played is not None:
        assert case.played.exists() and _has_speech(case.played)

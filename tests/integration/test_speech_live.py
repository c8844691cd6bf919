"""Live listening on a block stream (what a microphone gives), with real pocketsphinx."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from bus.errors import BackendUnavailableError
from speech.live import listen
from speech.protocols import Expectation, ObservationKind, PromptKind
from speech.sounddevice_backend import MicrophoneSource
from tests.fixtures.audio import HAVE_ESPEAK, VOCAB, Speaker, noisy

pytestmark = pytest.mark.skipif(not HAVE_ESPEAK, reason="espeak-ng not installed")
REQUEST = Expectation(PromptKind.REQUEST)


def blocks(samples: np.ndarray, size: int = 480) -> Iterator[np.ndarray]:
    for i in range(0, len(samples), size):
        yield samples[i:i + size]


@pytest.fixture(scope="module")
def recognizer():  # type: ignore[no-untyped-def]
    from speech.pocketsphinx_backend import PocketsphinxRecognizer

    return PocketsphinxRecognizer(VOCAB)


def test_a_spoken_request_streams_through(recognizer, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    speech = Speaker(tmp_path).audio("a coke for bob to office two").samples
    quiet = np.zeros(8000, np.int16)
    clip = _audio(np.concatenate([quiet, speech, quiet, quiet]))
    stream = noisy(clip, 30.0, np.random.default_rng(0)).samples
    started: list[int] = []
    consumed: list[int] = []

    def source() -> Iterator[np.ndarray]:
        for b in blocks(stream):
            consumed.append(len(b))
            yield b

    r = listen(source(), recognizer, REQUEST, on_speech_start=lambda: started.append(1))
    assert started == [1]  # the barge-in hook fired once
    assert dict(r.observation.slots) == {"item": "coke", "person": "bob", "room": "room2"}
    assert r.latency_s >= 0.25
    # It stopped reading soon after the speech ended (not at the end of the stream).
    assert sum(consumed) < len(stream) - 8000


def _audio(samples: np.ndarray):  # type: ignore[no-untyped-def]
    from speech.protocols import Audio

    return Audio(samples, 16000)


def test_no_speech_gives_up_after_wait(recognizer) -> None:  # type: ignore[no-untyped-def]
    r = listen(blocks(np.zeros(16000 * 30, np.int16)), recognizer, REQUEST, wait_s=2.0)
    assert r.observation.kind is ObservationKind.UNKNOWN and r.error is None
    assert r.audio_s <= 2.1


def test_a_stream_that_ends_mid_speech(recognizer, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    speech = Speaker(tmp_path).audio("office four").samples
    r = listen(blocks(np.concatenate([np.zeros(4000, np.int16), speech])), recognizer,
               Expectation(PromptKind.ASK_SLOT, "room"))
    assert r.observation.kind in (ObservationKind.VALUES, ObservationKind.UNKNOWN)


def test_microphone_missing_is_one_line() -> None:
    try:
        src = MicrophoneSource()
    except BackendUnavailableError as exc:
        assert "\n" not in str(exc) and "microphone" in str(exc)
    else:  # a machine with a microphone
        src.close()

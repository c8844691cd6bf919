"""The pyttsx3 wrapper never returns (or caches) an empty file when espeak writes none."""

from __future__ import annotations

import shutil

import pytest

from bus.errors import BackendUnavailableError

pytestmark = pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="needs espeak-ng")


def test_an_empty_run_is_retried_with_a_fresh_engine(monkeypatch: pytest.MonkeyPatch) -> None:
    from speech import pyttsx3_backend as backend

    synth = backend.Pyttsx3Synthesizer()
    real = synth._synthesise_now
    runs: list[str] = []

    def flaky(text: str) -> bytes:
        runs.append(text)
        return b"" if len(runs) == 1 else real(text)

    monkeypatch.setattr(synth, "_synthesise_now", flaky)
    data = synth.synthesise("which item is it")
    assert backend._has_frames(data) and len(runs) == 2
    synth.close()


def test_no_audio_at_all_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    from speech import pyttsx3_backend as backend

    synth = backend.Pyttsx3Synthesizer()
    monkeypatch.setattr(synth, "_synthesise_now", lambda text: b"")
    with pytest.raises(BackendUnavailableError, match="wrote no audio"):
        synth.synthesise("hello there")
    assert synth.cache.get(("hello there", synth.voice, synth.rate)) is None
    synth.close()

"""Audio front end: a WAV file or audio buffer -> VAD -> recogniser -> one Recognition with timings.

`AudioFrontend(recognizer)` reads and converts the audio (any rate, any channel count), finds the
first utterance with the energy VAD, and decodes it. A recogniser with a ``stream(expect)``
method (pocketsphinx) is fed in 100 ms chunks up to the moment the VAD detects the end, as it would
be live, so ``latency_s`` is the VAD hangover plus the decoder's work after the end was detected.
Other recognisers decode the utterance when it ends (latency = hangover + decode time).

Bad audio never raises: it is UNKNOWN with a one-line ``error``. Silence is UNKNOWN with no error.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Protocol

from bus.errors import KrrError
from speech.audio import TARGET_RATE, ensure_audio, read_wav
from speech.protocols import Audio, Expectation, Observation, Recognition, Recognizer
from speech.vad import VadSettings, find_utterance

#: Seconds of a file read at most (ten minutes of noise must not cost ten minutes).
MAX_READ_S = 60.0
_CHUNK = TARGET_RATE // 10


class _Stream(Protocol):
    def feed(self, samples: bytes, whole: bool = False) -> None: ...
    def finish(self) -> Recognition: ...


class AudioFrontend:
    """Turns one recorded answer into a Recognition (see the module docstring)."""

    def __init__(self, recognizer: Recognizer, vad: VadSettings | None = None,
                 max_read_s: float = MAX_READ_S) -> None:
        """Wrap a recogniser.

        Args:
            recognizer: An audio recogniser (pocketsphinx, vosk).
            vad: VAD settings (None: defaults, 0.25 s hangover).
            max_read_s: Seconds of a file read at most.
        """
        self.recognizer = recognizer
        self.name = recognizer.name
        self.vad = vad or VadSettings()
        self.max_read_s = max_read_s

    def recognize(self, utterance: Audio | Path | str, expect: Expectation) -> Recognition:
        """Recognise a WAV file (a path) or an audio buffer under an expectation."""
        start = time.perf_counter()
        try:
            if isinstance(utterance, Audio):
                audio = ensure_audio(utterance)
            else:
                audio = read_wav(utterance, max_seconds=self.max_read_s)
        except KrrError as exc:
            return self._failed(str(exc), start)
        except (TypeError, ValueError) as exc:
            return self._failed(f"unusable audio input ({exc})", start)
        return self._decode(audio, expect, start)

    def recognize_file(self, path: Path | str, expect: Expectation) -> Recognition:
        """Recognise a WAV file (same as `recognize` with a path)."""
        return self.recognize(Path(path), expect)

    def _failed(self, error: str, start: float) -> Recognition:
        return Recognition(Observation.unknown(), "", self.name,
                           decode_s=time.perf_counter() - start, error=error)

    def _decode(self, audio: Audio, expect: Expectation, start: float) -> Recognition:
        samples = audio.samples
        utt = find_utterance(samples, audio.sample_rate, self.vad)
        if utt is None:
            return Recognition(Observation.unknown(), "", self.name,
                               audio_s=len(samples) / audio.sample_rate,
                               decode_s=time.perf_counter() - start)
        # Live, the end is known `hangover_s` after the speech stops (or at the cut / end of file).
        hangover_s = self.vad.hangover_s
        segment = samples[utt.start:max(utt.detected, utt.end)]
        stream_of = getattr(self.recognizer, "stream", None)
        if callable(stream_of):
            try:
                stream: _Stream = stream_of(expect)
            except (ValueError, KrrError) as exc:
                return self._failed(f"cannot decode for {expect.kind.value}: {exc}", start)
            busy = 0.0
            failure: str | None = None
            try:
                for i in range(0, len(segment), _CHUNK):
                    t0 = time.perf_counter()
                    stream.feed(segment[i:i + _CHUNK].tobytes())
                    busy += time.perf_counter() - t0
            except RuntimeError as exc:  # the decoder refused the audio: this turn is lost
                failure = f"decoder failed: {' '.join(str(exc).split())}"
            rec = stream.finish()  # always, so the recogniser is free for the next turn
            if failure is not None:
                return self._failed(failure, start)
            return dataclasses.replace(rec, backend=self.name,
                                       audio_s=len(segment) / audio.sample_rate,
                                       decode_s=busy + rec.latency_s,
                                       latency_s=hangover_s + rec.latency_s)
        t0 = time.perf_counter()
        rec = self.recognizer.recognize(Audio(segment, audio.sample_rate), expect)
        after = time.perf_counter() - t0
        return dataclasses.replace(rec, backend=self.name,
                                   audio_s=len(segment) / audio.sample_rate,
                                   latency_s=hangover_s + after)

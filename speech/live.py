"""Live listening: audio blocks (a microphone) -> VAD -> streaming decoder -> one Recognition.

`listen(source, recognizer, expect)` reads 16 kHz mono int16 blocks from any iterable, tracks the
noise floor, and when speech starts calls `on_speech_start` (barge-in: stop the robot talking)
and opens the recogniser's stream, fed with a short pre-roll and then every block as it comes.
When the VAD hears `hangover_s` of silence the stream is finished, so the result arrives the
hangover plus a few milliseconds after the person stops. No speech within `wait_s` of audio is
UNKNOWN. `speech.sounddevice_backend.MicrophoneSource` is such an iterable over a microphone;
`stop` lets the caller abandon a listen that nobody waits for any more.

With an `EchoGate` the robot's own voice is nobody's turn: a frame the played reference explains
counts as silence for the VAD until an utterance started (so the echo neither starts one nor cuts
the robot off), and an utterance recognised as the robot's own words is dropped and listening goes
on. A frame's time is the source's `block_time_s` (when its latest block's first sample was
recorded) where it has one, else the block's arrival less its length.
"""

from __future__ import annotations

import collections
import dataclasses
import threading
import time
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np
import numpy.typing as npt

from speech.audio import TARGET_RATE
from speech.echo_gate import EchoGate
from speech.protocols import Audio, Expectation, Observation, Recognition, Recognizer
from speech.vad import FRAME_S, EnergyVad, VadSettings, frame_energy_db

_FRAME = round(TARGET_RATE * FRAME_S)


def listen(source: Iterable[npt.NDArray[np.int16]], recognizer: Recognizer,
           expect: Expectation, vad: VadSettings | None = None,
           on_speech_start: Callable[[], None] | None = None,
           wait_s: float = 8.0, stop: threading.Event | None = None,
           gate: EchoGate | None = None) -> Recognition:
    """Listen for one utterance and recognise it (see the module docstring).

    Args:
        source: 16 kHz mono int16 blocks of any length (e.g. 30 ms from a microphone).
        recognizer: An audio recogniser; one with ``stream(expect)`` decodes while you speak.
        expect: The question just asked.
        vad: VAD settings.
        on_speech_start: Called once when speech starts (barge-in hook).
        wait_s: Audio seconds to wait for speech before giving up (UNKNOWN, no error).
        stop: Set by another thread to give up at the next block (UNKNOWN).
        gate: Tells the robot's echo from the person (None: every sound is the person's).

    Returns:
        The recognition; ``latency_s`` is the hangover plus the work after the end was heard.
    """
    s = vad or VadSettings()
    detector = EnergyVad(s)
    pre: collections.deque[npt.NDArray[np.int16]] = collections.deque(
        maxlen=max(1, int(s.pre_roll_s / FRAME_S)))
    rest = np.zeros(0, np.int16)
    heard: list[npt.NDArray[np.int16]] = []
    stream: Any = None
    make_stream = getattr(recognizer, "stream", None)
    frames_seen = 0
    speech_frames = 0
    started_s = 0.0
    for block in source:
        if stop is not None and stop.is_set():
            break
        raw = np.asarray(block, dtype=np.int16).reshape(-1)
        t_block = getattr(source, "block_time_s", None)
        if t_block is None:
            t_block = time.monotonic() - len(raw) / TARGET_RATE
        t_data = float(t_block) - len(rest) / TARGET_RATE
        data = np.concatenate([rest, raw])
        n = len(data) // _FRAME
        rest = data[n * _FRAME:]
        frames = data[: n * _FRAME].reshape(n, _FRAME) if n else np.zeros((0, _FRAME), np.int16)
        energy = frame_energy_db(frames.reshape(-1), TARGET_RATE)
        for k, (frame, e) in enumerate(zip(frames, energy, strict=True)):
            frames_seen += 1
            t = t_data + k * FRAME_S
            level = float(e)
            if (gate is not None and not detector.in_speech and detector.floor_db is not None
                    and gate.is_echo(t, level)):
                level = min(level, detector.floor_db)
            event = detector.push(level)
            if event == "start":
                started_s = t
                if on_speech_start is not None:
                    on_speech_start()
                start = [*pre, frame]
                heard.extend(start)
                if callable(make_stream):
                    stream = make_stream(expect)
                    stream.feed(np.concatenate(start).tobytes())
                continue
            if detector.in_speech or event == "end":
                heard.append(frame)
                speech_frames += 1
                if stream is not None:
                    stream.feed(frame.tobytes())
                if event == "end" or speech_frames * FRAME_S >= s.max_utterance_s:
                    rec = _finish(recognizer, expect, stream, heard, s)
                    if gate is None or not gate.self_speech(rec.text, started_s):
                        return rec
                    gate.dropped.append(rec.text)  # the robot heard itself: listen on
                    heard, stream, speech_frames = [], None, 0
            else:
                pre.append(frame)
                if frames_seen * FRAME_S >= wait_s:
                    return Recognition(Observation.unknown(), "", recognizer.name,
                                       audio_s=frames_seen * FRAME_S)
    if heard and not (stop is not None and stop.is_set()):
        return _finish(recognizer, expect, stream, heard, s)
    return Recognition(Observation.unknown(), "", recognizer.name, audio_s=frames_seen * FRAME_S)


def _finish(recognizer: Recognizer, expect: Expectation, stream: Any,
            heard: list[npt.NDArray[np.int16]], s: VadSettings) -> Recognition:
    t0 = time.perf_counter()
    if stream is not None:
        rec: Recognition = stream.finish()
    else:
        rec = recognizer.recognize(Audio(np.concatenate(heard), TARGET_RATE), expect)
    after = time.perf_counter() - t0
    return dataclasses.replace(rec, audio_s=len(heard) * FRAME_S,
                               latency_s=s.hangover_s + after)

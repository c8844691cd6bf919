"""The runtime's live (microphone) listener on a block stream: real pocketsphinx, espeak-ng
speech cut into 30 ms blocks as a microphone would deliver them, barge-in hook included."""

from __future__ import annotations

import asyncio
import shutil
from pathlib import Path

import numpy as np
import pytest

from assistant.runtime.console import Console
from assistant.runtime.listeners import LiveListener
from speech.audio import read_wav
from speech.backends import make_recognizer
from speech.protocols import Expectation, ObservationKind, PromptKind, Vocabulary
from speech.recordings import espeak_wav

pytestmark = pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="needs espeak-ng")

VOCAB = Vocabulary(("coke", "coffee", "soda"), ("room1", "room2", "room3", "room4", "room5"),
                   ("john", "bob"))


def blocks_of(path: Path) -> list[np.ndarray]:
    audio = read_wav(path)
    pcm = np.concatenate([np.zeros(8000, np.int16), audio.samples, np.zeros(16000, np.int16)])
    return [pcm[i:i + 480] for i in range(0, len(pcm), 480)]


def test_spoken_confirmation_is_heard_and_cuts_the_robot_off(tmp_path: Path) -> None:
    espeak_wav("yes", tmp_path / "yes.wav")
    recognizer = make_recognizer("pocketsphinx", VOCAB)
    cut = []
    listener = LiveListener(blocks_of(tmp_path / "yes.wav"), recognizer, Console(True),
                            on_speech_start=lambda: cut.append(True))
    expect = Expectation(PromptKind.CONFIRM, slot="item", value="coke")
    rec = asyncio.run(asyncio.wait_for(listener.listen(expect), 60))
    assert rec is not None
    assert rec.observation.kind is ObservationKind.YES
    assert cut == [True]
    assert rec.backend == "pocketsphinx"


def test_silence_is_an_unknown_answer(tmp_path: Path) -> None:
    recognizer = make_recognizer("pocketsphinx", VOCAB)
    blocks = [np.zeros(480, np.int16) for _ in range(300)]
    listener = LiveListener(blocks, recognizer, Console(True), wait_s=2.0)
    rec = asyncio.run(asyncio.wait_for(listener.listen(Expectation(PromptKind.REQUEST)), 60))
    assert rec is not None and rec.observation.kind is ObservationKind.UNKNOWN

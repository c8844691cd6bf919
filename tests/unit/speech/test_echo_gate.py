"""`speech.echo_gate`: the robot's echo is explained by what it played, the person is not, and
the robot's own words are never the person's turn (synthetic sound on a fake clock)."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from speech import live
from speech.echo_gate import EchoGate, PlayedAudio
from speech.protocols import Audio, Expectation, Observation, PromptKind, Recognition

RATE = 16000
BLOCK = 480


def _speech(seconds: float, level: float, seed: int) -> np.ndarray:
    """Noise bursts with pauses: loud enough for the VAD, syllable-like."""
    rng = np.random.default_rng(seed)
    n = int(seconds * RATE)
    env = (np.sin(np.arange(n) / RATE * 2 * np.pi * 3) > -0.3).astype(np.float64)
    return np.clip(rng.normal(0, level, n) * env, -32768, 32767).astype(np.int16)


class TimedMic:
    """Blocks of `samples` with `block_time_s` as a microphone gives them, from `t0`."""

    def __init__(self, samples: np.ndarray, t0: float) -> None:
        self.samples = samples
        self.t0 = t0
        self.block_time_s: float | None = None

    def __iter__(self) -> Iterator[np.ndarray]:
        for i in range(0, len(self.samples) - BLOCK + 1, BLOCK):
            self.block_time_s = self.t0 + i / RATE
            yield self.samples[i:i + BLOCK]


class Echoes:
    """A recogniser that hears the robot's sentence in whatever it is given."""

    name = "fake"

    def __init__(self, text: str) -> None:
        self.text = text

    def recognize(self, utterance: Audio | str, expect: Expectation) -> Recognition:
        return Recognition(Observation.unknown(), self.text, self.name)


def _room(leak: float, person: np.ndarray | None, at_s: float = 1.5
          ) -> tuple[PlayedAudio, np.ndarray]:
    """3 s of robot speech played from t=10 s, heard at `leak`, 60 ms late; a person at `at_s`."""
    played = _speech(3.0, 3000.0, seed=1)
    reference = PlayedAudio()
    reference.started(10.0, played, RATE)
    reference.ended(13.0)
    reference.said("Which room should it go to?")
    mic = np.zeros(5 * RATE)
    d = int(0.06 * RATE)
    mic[d:d + len(played)] += played * leak
    if person is not None:
        k = int(at_s * RATE)
        mic[k:k + len(person)] += person
    mic += np.random.default_rng(3).normal(0, 30, len(mic))
    return reference, np.clip(mic, -32768, 32767).astype(np.int16)


def test_nothing_played_is_never_echo() -> None:
    gate = EchoGate(PlayedAudio())
    assert not gate.is_echo(5.0, -20.0)


def test_the_echo_alone_starts_no_utterance_and_cuts_nobody_off() -> None:
    for leak in (0.25, 0.6):
        reference, mic = _room(leak, None)
        cut: list[bool] = []
        rec = live.listen(TimedMic(mic, 10.0), Echoes("which room"),
                          Expectation(PromptKind.REQUEST), on_speech_start=lambda: cut.append(True),  # noqa: B023
                          wait_s=4.5, gate=EchoGate(reference))
        assert not cut, f"the echo at {leak:.0%} was taken for a barge-in"
        assert rec.text == ""


def test_without_a_gate_the_echo_is_an_utterance() -> None:
    _, mic = _room(0.25, None)
    rec = live.listen(TimedMic(mic, 10.0), Echoes("which room"),
                      Expectation(PromptKind.REQUEST), wait_s=4.5)
    assert rec.text == "which room"


def test_a_person_louder_than_the_echo_barges_in() -> None:
    reference, mic = _room(0.25, _speech(1.0, 3000.0, seed=2))
    cut: list[bool] = []
    live.listen(TimedMic(mic, 10.0), Echoes("room two"), Expectation(PromptKind.REQUEST),
                on_speech_start=lambda: cut.append(True), wait_s=4.5,
                gate=EchoGate(reference))
    assert cut


def test_the_robots_own_words_are_dropped_and_the_persons_kept() -> None:
    gate = EchoGate(PlayedAudio())
    gate.played.started(10.0, np.full(RATE, 3000, np.int16), RATE)
    gate.played.ended(11.0)
    gate.played.said("Here is a coke for Bob in room two. Is that right?")
    assert gate.self_speech("is that right", started_s=10.8)
    assert gate.self_speech("right", started_s=11.2)  # the echo's reverberation
    assert not gate.self_speech("yes", started_s=10.8)
    assert not gate.self_speech("right", started_s=14.0)  # long after: the person's

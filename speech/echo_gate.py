"""Self-speech is never a turn: what the robot played, and whether a microphone frame is its echo.

The robot's loudspeaker leaks into its microphone (a laptop, a robot with both on one body); an
echo canceller takes most of it out, never all. The runtime knows what it plays and when:
`PlayedAudio` keeps each playback's 10 ms frame energies on the monotonic clock (from the
player's first callback) and the sentences said. `EchoGate` judges a microphone frame:

* the person's when nothing played within `window_s` before it (the echo's latency plus the
  room's reverberation), or when its energy is beyond what the played reference explains: the
  loudest frame played in that window, plus the echo path's gain, plus `margin_db`. The gain is
  learnt as a high quantile of (microphone - reference) over the last frames judged echo
  (`history` of them, kept across playbacks: the room does not change between sentences), but
  not while someone else may be talking (`hold_s` after a frame judged the person's: their
  quieter syllables must not teach the gate that the echo is loud); until
  `warmup` frames are in, it is 0 dB (the echo as loud as the loudspeaker), so a person who
  talks over the first moment of the robot's very first sentence is taken for its echo. It is
  never taken below `min_gain_db`: an echo canceller's residue comes in bursts (while it
  converges, when it resyncs) far above its usual level, and a person who barges in speaks
  about as loud as the loudspeaker plays, so a barge-in needs to be no louder than
  `min_gain_db + margin_db` (-8 dB) below what the loudspeaker plays;
* `self_speech(text, started_s)` is a recognised utterance's second test: one that began while
  the robot played (or in the window after) and whose words are all the robot's own words of
  the last sentences is the robot hearing itself.
"""

from __future__ import annotations

import re
import threading
from collections import deque
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from speech.vad import FRAME_S, frame_energy_db

_KEEP = 8
"""Playbacks (and sentences) remembered."""


@dataclass
class _Playback:
    start_s: float
    energy_db: npt.NDArray[np.float64]
    end_s: float | None = None


@dataclass
class PlayedAudio:
    """What the loudspeaker played, as frame energies on the monotonic clock (thread-safe)."""

    _playbacks: deque[_Playback] = field(default_factory=lambda: deque(maxlen=_KEEP))
    _texts: deque[str] = field(default_factory=lambda: deque(maxlen=_KEEP))
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def started(self, start_s: float, samples: npt.NDArray[np.int16], rate: int) -> None:
        """A playback of `samples` at `rate` Hz reached the loudspeaker at `start_s`."""
        energy = frame_energy_db(np.asarray(samples, np.int16), rate)
        with self._lock:
            self._playbacks.append(_Playback(start_s, energy))

    def ended(self, end_s: float) -> None:
        """The latest playback ended (or was cut off) at `end_s`."""
        with self._lock:
            if self._playbacks and self._playbacks[-1].end_s is None:
                self._playbacks[-1].end_s = end_s

    def said(self, text: str) -> None:
        """The robot says `text` (before or while it plays)."""
        with self._lock:
            self._texts.append(text)

    def level_db(self, t0: float, t1: float) -> float | None:
        """The loudest 10 ms frame played between `t0` and `t1` (None: nothing played)."""
        best: float | None = None
        with self._lock:
            for p in self._playbacks:
                end = p.start_s + len(p.energy_db) * FRAME_S
                if p.end_s is not None:
                    end = min(end, p.end_s)
                if end <= t0 or p.start_s >= t1:
                    continue
                i0 = max(0, int((t0 - p.start_s) / FRAME_S))
                i1 = min(len(p.energy_db), int((min(t1, end) - p.start_s) / FRAME_S) + 1)
                if i1 > i0:
                    e = float(np.max(p.energy_db[i0:i1]))
                    best = e if best is None else max(best, e)
        return best

    def last_end_s(self) -> float | None:
        """When the latest playback ended (its nominal end while it plays; None: none yet)."""
        with self._lock:
            if not self._playbacks:
                return None
            p = self._playbacks[-1]
            nominal = p.start_s + len(p.energy_db) * FRAME_S
            return nominal if p.end_s is None else min(nominal, p.end_s)

    def words(self) -> set[str]:
        """The words of the sentences said lately."""
        with self._lock:
            return {w for t in self._texts for w in _words(t)}


def _words(text: str) -> list[str]:
    return re.findall(r"[a-z0-9']+", text.lower())


class EchoGate:
    """Judges microphone frames against `PlayedAudio` (see the module docstring)."""

    def __init__(self, played: PlayedAudio, margin_db: float = 6.0, window_s: float = 0.45,
                 quantile: float = 95.0, history: int = 300, warmup: int = 8,
                 min_gain_db: float = -14.0, hold_s: float = 0.3) -> None:
        self.played = played
        self.margin_db = margin_db
        self.window_s = window_s
        self.quantile = quantile
        self.warmup = warmup
        self.min_gain_db = min_gain_db
        self.hold_s = hold_s
        self._hold_until = float("-inf")
        self._history: deque[float] = deque(maxlen=history)
        self.gain_db = 0.0
        """The echo path's gain as learnt: microphone over loudspeaker, dB."""
        self.explained = 0
        """Frames judged echo so far."""
        self.dropped: list[str] = []
        """Utterances recognised as the robot's own words, in order."""

    def is_echo(self, t: float, energy_db: float) -> bool:
        """Whether a microphone frame heard at `t` (monotonic) is explained by the echo."""
        ref = self.played.level_db(t - self.window_s, t)
        if ref is None:
            return False
        d = energy_db - ref
        echo = d < self.gain_db + self.margin_db
        if not echo:
            self._hold_until = t + self.hold_s
        elif t > self._hold_until:  # learn from the echo alone, never from double talk
            self._history.append(d)
            if len(self._history) >= self.warmup:
                self.gain_db = max(self.min_gain_db,
                                   float(np.percentile(self._history, self.quantile)))
        self.explained += int(echo)
        return echo

    def self_speech(self, text: str, started_s: float) -> bool:
        """Whether a recognised utterance that began at `started_s` is the robot's own words."""
        words = _words(text)
        end = self.played.last_end_s()
        if not words or end is None or started_s > end + self.window_s:
            return False
        return set(words) <= self.played.words()

"""Energy voice activity detection: finds where an utterance starts and ends after a short silence.

Frames of 10 ms are speech when their energy is `start_db` above the noise floor (and above an
absolute floor); an utterance starts after `min_speech_s` of speech and ends after `hangover_s` of
frames below `stop_db` above the floor (hysteresis). The hangover (0.25 s by default) is what the
end of speech costs in latency, much less than a recogniser's own one-second endpointer.

For a file the floor is a low percentile of the clip's frame energies; for a live stream it is
tracked (falls at once, rises slowly), starting from the first frames.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FRAME_S = 0.01


@dataclass(frozen=True, slots=True)
class VadSettings:
    """Thresholds and timings of the energy VAD."""

    start_db: float = 12.0
    """A frame is speech when this many dB above the noise floor."""
    stop_db: float = 8.0
    """During speech, a frame stays speech while this many dB above the floor."""
    min_level_dbfs: float = -55.0
    """Frames quieter than this (dB full scale) are never speech."""
    min_speech_s: float = 0.05
    """Speech must last this long to start an utterance (clicks do not)."""
    hangover_s: float = 0.25
    """Silence that ends an utterance."""
    pre_roll_s: float = 0.15
    """Audio kept before the detected start (word onsets are quiet)."""
    max_utterance_s: float = 20.0
    """An utterance is cut here even if the speaker (or the noise) goes on."""
    floor_percentile: float = 10.0
    """Percentile of frame energies taken as the noise floor of a file."""
    floor_rise_db_s: float = 3.0
    """How fast a stream's floor may rise (dB per second)."""


@dataclass(frozen=True, slots=True)
class Utterance:
    """Where speech was found, in samples of the analysed audio."""

    start: int
    """First sample kept (pre-roll included)."""
    end: int
    """First sample after the speech (before the hangover)."""
    detected: int
    """Sample at which the end was detected (end + hangover, or the cut)."""
    cut: bool
    """True when the utterance hit `max_utterance_s` (or the end of the audio) before silence."""


def frame_energy_db(samples: npt.NDArray[np.int16], rate: int) -> npt.NDArray[np.float64]:
    """Energy of each 10 ms frame in dB full scale (vectorised; a partial last frame is dropped)."""
    n = max(1, round(rate * FRAME_S))
    frames = len(samples) // n
    if frames == 0:
        return np.zeros(0)
    x = samples[: frames * n].astype(np.float64).reshape(frames, n) / 32768.0
    power = np.mean(x * x, axis=1)
    out: npt.NDArray[np.float64] = 10.0 * np.log10(power + 1e-12)
    return out


def level_snr_db(samples: npt.NDArray[np.int16], rate: int) -> float:
    """An utterance's speech level over its noise floor, in dB (0 for no frames).

    The 95th percentile of its 10 ms frame energies less the 10th (the pauses and the VAD's
    pre-roll). White noise mixed in at 20, 10 and 5 dB SNR over espeak-ng speech reads 25-27,
    16-17 and 11-13.
    """
    energy = frame_energy_db(samples, rate)
    if energy.size == 0:
        return 0.0
    return float(np.percentile(energy, 95) - np.percentile(energy, 10))


class EnergyVad:
    """Streaming detector: feed frame energies, learn when an utterance starts and ends."""

    def __init__(self, settings: VadSettings | None = None, floor_db: float | None = None) -> None:
        """Create a detector; `floor_db` fixes the noise floor (None: track it)."""
        self.settings = settings or VadSettings()
        self._fixed = floor_db is not None
        self.floor_db = floor_db
        self.in_speech = False
        self.frame = 0
        self._run = 0
        self._quiet = 0
        self.start_frame: int | None = None
        self.end_frame: int | None = None

    def _update_floor(self, e: float) -> None:
        if self._fixed:
            return
        if self.floor_db is None or e < self.floor_db:
            self.floor_db = e
        elif not self.in_speech:
            self.floor_db += self.settings.floor_rise_db_s * FRAME_S

    @property
    def quiet_frames(self) -> int:
        """Frames of silence since the last speech frame (during an utterance)."""
        return self._quiet

    def push(self, e: float) -> str | None:
        """Take one frame's energy; returns "start", "end" or None."""
        s = self.settings
        self._update_floor(e)
        floor = self.floor_db if self.floor_db is not None else e
        event: str | None = None
        if not self.in_speech:
            loud = e >= floor + s.start_db and e >= s.min_level_dbfs
            self._run = self._run + 1 if loud else 0
            if self._run * FRAME_S >= s.min_speech_s:
                self.in_speech = True
                self.start_frame = self.frame - self._run + 1
                self._quiet = 0
                event = "start"
        else:
            loud = e >= floor + s.stop_db and e >= s.min_level_dbfs
            self._quiet = 0 if loud else self._quiet + 1
            if self._quiet * FRAME_S >= s.hangover_s:
                self.in_speech = False
                self.end_frame = self.frame - self._quiet + 1
                self._run = 0
                event = "end"
        self.frame += 1
        return event


def find_utterance(samples: npt.NDArray[np.int16], rate: int,
                   settings: VadSettings | None = None) -> Utterance | None:
    """The first utterance in a clip, or None when it holds no speech.

    Args:
        samples: Mono int16 audio.
        rate: Its sample rate.
        settings: VAD settings (None: defaults).

    Returns:
        The utterance's span; `cut` tells whether it ended by silence or was cut.
    """
    s = settings or VadSettings()
    energy = frame_energy_db(samples, rate)
    if energy.size == 0:
        return None
    # The floor is the quieter of a low percentile and the quietest 100 ms: a clip that is
    # mostly speech still has a pause somewhere.
    floor = float(np.percentile(energy, s.floor_percentile))
    if energy.size >= 10:
        smooth = np.convolve(energy, np.full(10, 0.1), mode="valid")
        floor = min(floor, float(smooth.min()))
    vad = EnergyVad(s, floor_db=floor)
    n = max(1, round(rate * FRAME_S))
    max_frames = int(s.max_utterance_s / FRAME_S)
    pre = int(s.pre_roll_s / FRAME_S)
    for i, e in enumerate(energy):
        event = vad.push(float(e))
        if vad.in_speech and vad.start_frame is not None and i - vad.start_frame >= max_frames:
            start = max(0, vad.start_frame - pre)
            return Utterance(start * n, (i + 1) * n, (i + 1) * n, cut=True)
        if event == "end" and vad.start_frame is not None and vad.end_frame is not None:
            start = max(0, vad.start_frame - pre)
            return Utterance(start * n, vad.end_frame * n, (i + 1) * n, cut=False)
    if vad.in_speech and vad.start_frame is not None:
        start = max(0, vad.start_frame - pre)
        end = min(len(samples), (vad.frame - vad.quiet_frames) * n)
        return Utterance(start * n, end, len(samples), cut=True)
    return None

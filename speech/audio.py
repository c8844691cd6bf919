"""Audio in: WAV files and raw arrays to 16 kHz mono int16, with one clear error for bad input."""

from __future__ import annotations

import io
import math
import wave
from pathlib import Path

import numpy as np
import numpy.typing as npt
from scipy.signal import resample_poly

from bus.errors import AudioError
from speech.protocols import Audio

#: The rate every recogniser here decodes at.
TARGET_RATE = 16000
#: Longest utterance kept, in seconds; longer input is cut (a turn is a sentence, not a lecture).
MAX_UTTERANCE_S = 20.0

_WIDTHS = {1: np.uint8, 2: np.int16, 4: np.int32}


def read_wav(path: Path | str, max_seconds: float | None = None) -> Audio:
    """Read a PCM WAV file at any rate and channel count as 16 kHz mono int16.

    Args:
        path: The file.
        max_seconds: Read at most this many seconds of the file (None: all of it). Keeps ten
            minutes of noise from costing ten minutes of decoding.

    Returns:
        The converted audio.

    Raises:
        AudioError: The file is missing, empty, not a PCM WAV, truncated or has no samples.
    """
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise AudioError(f"{p}: cannot read audio ({exc.strerror or exc})") from None
    return decode_wav(data, str(p), max_seconds)


def decode_wav(data: bytes, name: str = "<audio>", max_seconds: float | None = None) -> Audio:
    """Decode WAV bytes (see `read_wav`); `name` is used in error messages."""
    if not data:
        raise AudioError(f"{name}: empty file, no audio")
    if data[:4] != b"RIFF" or data[8:12] != b"WAVE":
        raise AudioError(f"{name}: not a WAV file (no RIFF/WAVE header)")
    try:
        with wave.open(io.BytesIO(data), "rb") as w:
            channels, width, rate = w.getnchannels(), w.getsampwidth(), w.getframerate()
            declared = w.getnframes()
            limit = declared
            if max_seconds is not None and rate > 0:
                limit = min(declared, max(1, math.ceil(max_seconds * rate)))
            raw = w.readframes(limit)
    except (wave.Error, EOFError, ValueError) as exc:
        raise AudioError(f"{name}: unreadable WAV ({exc})") from None
    if width not in _WIDTHS:
        raise AudioError(f"{name}: unsupported sample width of {width} bytes (use 8/16/32-bit PCM)")
    if rate <= 0 or channels <= 0:
        raise AudioError(f"{name}: bad WAV header (rate {rate}, channels {channels})")
    frame = width * channels
    got = len(raw) // frame
    if got == 0:
        raise AudioError(f"{name}: WAV holds no samples")
    if got < limit:
        raise AudioError(f"{name}: truncated WAV (header says {limit} frames, file has {got})")
    samples = np.frombuffer(raw[: got * frame], dtype=_WIDTHS[width]).reshape(-1, channels)
    return to_audio(samples, rate)


def to_audio(samples: npt.ArrayLike, sample_rate: int) -> Audio:
    """Convert samples [n] or [n, channels] (any PCM or float dtype, any rate) to 16 kHz mono int16.

    Floats are taken as [-1, 1]; uint8 as offset binary; wider integers are scaled to 16 bits.

    Raises:
        AudioError: No samples, a bad rate or non-finite values.
    """
    arr = np.asarray(samples)
    if sample_rate <= 0:
        raise AudioError(f"bad sample rate {sample_rate}")
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[0] == 0 or arr.shape[1] == 0:
        raise AudioError(f"audio must be [samples] or [samples, channels], got shape {arr.shape}")
    if arr.dtype == np.int16 and arr.shape[1] == 1 and sample_rate == TARGET_RATE:
        return Audio(np.ascontiguousarray(arr[:, 0]), TARGET_RATE)
    if arr.dtype == np.uint8:
        x = (arr.astype(np.float64) - 128.0) / 128.0
    elif arr.dtype == np.int16:
        x = arr.astype(np.float64) / 32768.0
    elif arr.dtype == np.int32:
        x = arr.astype(np.float64) / 2147483648.0
    elif np.issubdtype(arr.dtype, np.floating):
        x = arr.astype(np.float64)
    else:
        raise AudioError(f"unsupported sample type {arr.dtype}")
    if not np.isfinite(x).all():
        raise AudioError("audio holds NaN or infinite samples")
    mono = x.mean(axis=1)
    if sample_rate != TARGET_RATE:
        g = math.gcd(int(sample_rate), TARGET_RATE)
        mono = resample_poly(mono, TARGET_RATE // g, int(sample_rate) // g)
    pcm = np.clip(np.round(mono * 32768.0), -32768, 32767).astype(np.int16)
    return Audio(pcm, TARGET_RATE)


def ensure_audio(audio: Audio) -> Audio:
    """Check an `Audio` value and convert it to 16 kHz mono int16 if it is not already.

    Raises:
        AudioError: Not audio, empty, or unconvertible.
    """
    if not isinstance(audio, Audio):
        raise AudioError(f"expected Audio, got {type(audio).__name__}")
    samples = np.asarray(audio.samples)
    if samples.size == 0:
        raise AudioError("audio holds no samples")
    if audio.sample_rate == TARGET_RATE and samples.dtype == np.int16 and samples.ndim == 1:
        return audio
    return to_audio(samples, int(audio.sample_rate))


def duration_s(audio: Audio) -> float:
    """Length in seconds."""
    return float(len(audio.samples)) / float(audio.sample_rate)


def write_wav(path: Path | str, audio: Audio) -> None:
    """Write mono int16 audio as a WAV file."""
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(int(audio.sample_rate))
        w.writeframes(np.asarray(audio.samples, dtype=np.int16).tobytes())


def utterance_samples(utterance: Audio | str, backend: str) -> npt.NDArray[np.int16]:
    """What an audio back end decodes: 16 kHz mono int16, cut at `MAX_UTTERANCE_S`.

    Raises:
        TypeError: `utterance` is text (audio back ends take audio).
        AudioError, ValueError: the audio is unusable.
    """
    if isinstance(utterance, str):
        raise TypeError(f"the {backend} recogniser takes audio, not text")
    return ensure_audio(utterance).samples[: int(MAX_UTTERANCE_S * TARGET_RATE)]

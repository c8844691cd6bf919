import wave
from pathlib import Path

import numpy as np
import pytest

from bus.errors import AudioError
from speech.audio import decode_wav, ensure_audio, read_wav, to_audio, write_wav
from speech.protocols import Audio
from tests.fixtures.audio import write_raw_wav


def tone(rate: int, seconds: float, freq: float = 440.0) -> np.ndarray:
    t = np.arange(int(rate * seconds)) / rate
    return np.sin(2 * np.pi * freq * t)


@pytest.mark.parametrize("rate", [8000, 11025, 16000, 22050, 44100, 48000])
@pytest.mark.parametrize("channels", [1, 2])
def test_any_rate_and_channels_become_16k_mono(tmp_path: Path, rate: int, channels: int) -> None:
    x = (tone(rate, 0.5) * 10000).astype(np.int16)
    data = np.repeat(x[:, None], channels, axis=1)
    a = read_wav(write_raw_wav(tmp_path / "x.wav", data, rate, channels))
    assert a.sample_rate == 16000
    assert a.samples.dtype == np.int16 and a.samples.ndim == 1
    assert abs(len(a.samples) - 8000) <= 2
    assert np.abs(a.samples).max() > 8000  # the tone survives the resampling


def test_sample_widths(tmp_path: Path) -> None:
    x = tone(16000, 0.2)
    u8 = np.round(x * 100 + 128).astype(np.uint8)
    i32 = np.round(x * 2**30).astype(np.int32)
    for arr, width in ((u8, 1), (i32, 4)):
        a = read_wav(write_raw_wav(tmp_path / f"w{width}.wav", arr, 16000, 1, width))
        assert np.abs(a.samples).max() > 10000
    with pytest.raises(AudioError, match="sample width of 3 bytes"):
        read_wav(write_raw_wav(tmp_path / "w3.wav", np.zeros(30, np.uint8), 16000, 1, 3))


def test_stereo_is_mixed_down() -> None:
    left = np.full(1600, 10000, np.int16)
    a = to_audio(np.stack([left, -left], axis=1), 16000)
    assert np.abs(a.samples).max() == 0


def test_float_input_and_roundtrip(tmp_path: Path) -> None:
    a = to_audio(tone(16000, 0.1).astype(np.float32), 16000)
    write_wav(tmp_path / "r.wav", a)
    b = read_wav(tmp_path / "r.wav")
    assert np.array_equal(a.samples, b.samples)


def test_max_seconds_reads_only_the_start(tmp_path: Path) -> None:
    p = write_raw_wav(tmp_path / "long.wav", np.zeros(16000 * 5, np.int16), 16000)
    assert len(read_wav(p, max_seconds=1.0).samples) == 16000


def test_errors_are_one_line_and_name_the_file(tmp_path: Path) -> None:
    empty = tmp_path / "empty.wav"
    empty.write_bytes(b"")
    with pytest.raises(AudioError, match=r"empty\.wav: empty file"):
        read_wav(empty)
    text = tmp_path / "notes.wav"
    text.write_text("hello, not audio at all")
    with pytest.raises(AudioError, match="not a WAV file"):
        read_wav(text)
    with pytest.raises(AudioError, match="cannot read audio"):
        read_wav(tmp_path / "missing.wav")
    good = write_raw_wav(tmp_path / "good.wav", np.ones(16000, np.int16), 16000)
    cut = tmp_path / "cut.wav"
    cut.write_bytes(good.read_bytes()[:2000])
    with pytest.raises(AudioError, match="truncated"):
        read_wav(cut)
    header_only = tmp_path / "hdr.wav"
    header_only.write_bytes(good.read_bytes()[:44])
    with pytest.raises(AudioError):
        read_wav(header_only)
    zero = write_raw_wav(tmp_path / "zero.wav", np.zeros(0, np.int16), 16000)
    with pytest.raises(AudioError, match="no samples"):
        read_wav(zero)
    with pytest.raises(AudioError):
        decode_wav(b"RIFF\x00\x00\x00\x00WAVEjunkjunk", "junk")


def test_ensure_audio_rejects_bad_buffers() -> None:
    for bad in (Audio(np.zeros(0, np.int16), 16000), Audio(np.zeros(10, np.int16), 0),
                Audio(np.full(10, np.nan), 16000), "audio"):
        with pytest.raises(AudioError):
            ensure_audio(bad)  # type: ignore[arg-type]
    ok = ensure_audio(Audio(np.zeros(800, np.int16), 8000))
    assert ok.sample_rate == 16000 and len(ok.samples) == 1600


def test_wave_module_agrees(tmp_path: Path) -> None:
    write_wav(tmp_path / "a.wav", Audio(np.zeros(160, np.int16), 16000))
    with wave.open(str(tmp_path / "a.wav")) as w:
        assert (w.getnchannels(), w.getsampwidth(), w.getframerate()) == (1, 2, 16000)

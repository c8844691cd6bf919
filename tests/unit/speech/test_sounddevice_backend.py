"""The PortAudio adapter around the library: device lookup and the stream resampler, on a fake
sounddevice (the virtual-room tests run the real one)."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from bus.errors import BackendUnavailableError, BadInputError
from speech import sounddevice_backend as backend
from speech.sounddevice_backend import StreamResampler, find_device


def _fake(devices: list[dict[str, Any]], default: tuple[int, int]) -> SimpleNamespace:
    return SimpleNamespace(
        query_hostapis=lambda: [{"name": "ALSA"}],
        query_devices=lambda: devices,
        default=SimpleNamespace(device=default))


def _dev(index: int, name: str, inputs: int, outputs: int) -> dict[str, Any]:
    return {"index": index, "name": name, "hostapi": 0, "max_input_channels": inputs,
            "max_output_channels": outputs, "default_samplerate": 48000.0}


@pytest.fixture
def machine(monkeypatch: pytest.MonkeyPatch) -> None:
    devices = [_dev(0, "HDA Intel PCH: ALC892 Analog (hw:0,0)", 2, 2),
               _dev(1, "USB Headset: Audio (hw:1,0)", 1, 2),
               _dev(2, "pulse", 32, 32), _dev(3, "default", 32, 32)]
    monkeypatch.setattr(backend, "sounddevice", _fake(devices, (3, 3)))


@pytest.mark.usefixtures("machine")
def test_devices_are_found_by_index_name_or_a_unique_part_of_it() -> None:
    assert find_device(None, "input").name == "default"
    assert find_device("1", "input").name.startswith("USB Headset")
    assert find_device("pulse", "output").index == 2
    assert find_device("usb", "output").index == 1
    assert find_device("HDA", "input").inputs == 2


@pytest.mark.usefixtures("machine")
def test_an_unknown_or_ambiguous_device_is_one_line_naming_the_choices() -> None:
    with pytest.raises(BadInputError, match=r"--mic-device 'nosuch' is not an input device"
                       r" \(the inputs: 0 'HDA") as err:
        find_device("nosuch", "input")
    assert "\n" not in str(err.value)
    with pytest.raises(BadInputError, match="--speaker-device 'hw' names several"):
        find_device("hw", "output")
    with pytest.raises(BadInputError, match="is not an output device"):
        find_device("9", "output")


def test_no_device_at_all_is_unavailable_not_bad_input(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(backend, "sounddevice", _fake([_dev(0, "out only", 0, 2)], (-1, 0)))
    with pytest.raises(BackendUnavailableError, match="no microphone found"):
        find_device(None, "input")
    assert find_device(None, "output").name == "out only"


def test_no_portaudio_is_one_line(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(backend, "sounddevice", None)
    with pytest.raises(BackendUnavailableError, match="install PortAudio"):
        backend.list_devices()


def test_resampling_in_blocks_matches_one_pass_and_keeps_the_tone() -> None:
    rate = 48000
    t = np.arange(rate) / rate
    x = (8000 * np.sin(2 * np.pi * 440 * t)).astype(np.int16)
    r = StreamResampler(rate, 16000)
    out = np.concatenate([r.push(x[i:i + 1440]) for i in range(0, len(x), 1440)])
    whole = StreamResampler(rate, 16000).push(x)
    assert abs(len(out) - 16000) <= 1
    # No clicks at block edges: in blocks is the same as in one go.
    n = min(len(out), len(whole))
    assert int(np.abs(out[:n].astype(np.int32) - whole[:n]).max()) <= 1
    spectrum = np.abs(np.fft.rfft(out[1000:15000].astype(np.float64)))
    assert abs(np.argmax(spectrum) * 16000 / 14000 - 440) < 2
    assert 7000 < np.abs(out[1000:15000]).max() < 8500


def test_resampling_up_from_an_odd_rate() -> None:
    r = StreamResampler(11025, 16000)
    out = np.concatenate([r.push(np.zeros(331, np.int16)) for _ in range(100)])
    assert abs(len(out) - round(33100 * 16000 / 11025)) <= 1
    assert out.dtype == np.int16

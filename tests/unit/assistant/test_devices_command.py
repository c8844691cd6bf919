"""`krr-assistant devices` and the device options of `run`, on a fake sounddevice."""

from __future__ import annotations

import json
from types import SimpleNamespace

import pytest

from assistant.cli import main
from speech import sounddevice_backend as backend


def _machine(monkeypatch: pytest.MonkeyPatch, devices: list[dict[str, object]]) -> None:
    monkeypatch.setattr(backend, "sounddevice", SimpleNamespace(
        query_hostapis=lambda: [{"name": "ALSA"}], query_devices=lambda: devices,
        default=SimpleNamespace(device=(1, 0))))


def _dev(index: int, name: str, inputs: int, outputs: int) -> dict[str, object]:
    return {"index": index, "name": name, "hostapi": 0, "max_input_channels": inputs,
            "max_output_channels": outputs, "default_samplerate": 44100.0}


def test_devices_lists_inputs_and_outputs_with_the_defaults(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    _machine(monkeypatch, [_dev(0, "speakers", 0, 2), _dev(1, "headset", 1, 2)])
    assert main(["devices"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "input devices:"
    assert out[1].startswith(" *   1  headset")
    assert "output devices:" in out and any(x.startswith(" *   0  speakers") for x in out)
    assert main(["devices", "--json"]) == 0
    docs = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    assert [d["name"] for d in docs] == ["speakers", "headset"]


def test_no_devices_is_one_line(monkeypatch: pytest.MonkeyPatch,
                                capsys: pytest.CaptureFixture[str]) -> None:
    _machine(monkeypatch, [])
    assert main(["devices"]) == 0
    assert capsys.readouterr().out.strip().startswith("no sound devices found")


def test_an_unknown_mic_device_exits_2_in_one_line(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
        tmp_path: object) -> None:
    _machine(monkeypatch, [_dev(0, "speakers", 0, 2), _dev(1, "headset", 1, 2)])
    rc = main(["run", "--mic", "--mic-device", "nosuch", "--sim", "grid", "--no-learn",
               "--state-dir", str(tmp_path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert err == ["krr-assistant run: error: --mic-device 'nosuch' is not an input device "
                   "(the inputs: 1 'headset')"]

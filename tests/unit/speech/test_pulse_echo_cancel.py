"""`speech.pulse_echo_cancel` where it cannot work: one line of data, never a traceback."""

from __future__ import annotations

import pytest

from assistant.cli import main
from speech import pulse_echo_cancel


def test_without_pactl_it_says_why(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(pulse_echo_cancel.shutil, "which", lambda name: None)
    ec = pulse_echo_cancel.enable()
    assert not ec.on and ec.error is not None and "pactl" in ec.error
    assert pulse_echo_cancel.disable().error is not None


def test_without_a_sound_server_devices_exits_1_in_one_line(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setenv("PULSE_SERVER", "unix:/nonexistent/native")
    assert main(["devices", "--echo-cancel"]) == 1
    out = capsys.readouterr().out.splitlines()
    assert out and out[0].startswith(("echo cancellation unavailable", "pactl is missing")), out

"""`krr-assistant sim`: one line on start, bad input exits 2 with one line, Ctrl-C stops cleanly."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from assistant.cli import main
from tests.fixtures.net import free_port

pytestmark = pytest.mark.sim

ROOT = Path(__file__).resolve().parents[2]


def _zenoh_file(tmp_path: Path) -> Path:
    cfg = {"mode": "peer", "listen": {"endpoints": [f"tcp/127.0.0.1:{free_port()}"]},
           "scouting": {"multicast": {"enabled": False}}}
    path = tmp_path / "zenoh.json5"
    path.write_text(json.dumps(cfg))
    return path


def test_bad_blocking_rate_is_one_line_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sim", "--br", "1.5"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["krr-assistant sim: error: --br must be in [0, 1], not 1.5"]


def test_bad_map_file_is_one_line_exit_2(tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("width = 5\nheight = [\n")
    assert main(["sim", "--map", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "bad.toml: not valid TOML" in err[0]


def test_runs_for_a_while_and_prints_one_start_line(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["sim", "--sim-time", "2", "--zenoh-config", str(_zenoh_file(tmp_path)),
                 "--robot", "clitest", "--json"])
    assert code == 0
    lines = capsys.readouterr().out.strip().splitlines()
    start, stop = json.loads(lines[0]), json.loads(lines[-1])
    assert start["event"] == "started" and start["robot"] == "clitest"
    assert start["map"] == "office_small"
    assert stop["event"] == "stopped" and stop["sim_time"] == pytest.approx(2.0)


def test_ctrl_c_stops_cleanly(tmp_path: Path) -> None:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen(
        [sys.executable, "-m", "assistant.cli", "sim", "--zenoh-config",
         str(_zenoh_file(tmp_path)), "--robot", "ctrlc"],
        cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        first = proc.stdout.readline()
        assert first.startswith("sim: map office_small (30x30, 0.5 m cells) as ctrlc on ")
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=15)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)
    assert proc.returncode == 0, err
    assert out == ""  # exactly one line on stdout
    assert "Traceback" not in err
    assert "sim: stopped after" in err


def test_gui_without_display_is_one_line_exit_2(monkeypatch: pytest.MonkeyPatch,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    if not sys.platform.startswith("linux"):
        pytest.skip("the display check is for Linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["sim", "--gui"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["krr-assistant sim: error: --gui needs a display (DISPLAY is not set); "
                   "leave out --gui to run headless"]

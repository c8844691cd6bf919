"""`krr-assistant devices --echo-cancel` in a private sound server (`tests.fixtures.room`):
the WebRTC canceller is loaded over the default microphone and loudspeaker and made the
default, once however often it is asked for, and `--no-echo-cancel` takes it away."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.fixtures.room import ECHO_25, HAVE_PULSEAUDIO, SKIP_REASON, Room

pytestmark = pytest.mark.skipif(not HAVE_PULSEAUDIO, reason=SKIP_REASON)


def _devices(room: Room, *args: str) -> dict[str, object]:
    out = subprocess.run([sys.executable, "-m", "assistant.cli", "devices", "--json", *args],
                         env={**os.environ, **room.env}, capture_output=True, text=True,
                         timeout=60)
    doc: dict[str, object] = json.loads(out.stdout.splitlines()[0])
    return doc


def test_echo_cancel_on_twice_then_off(tmp_path: Path) -> None:
    with Room(tmp_path / "room", ECHO_25) as room:
        on = _devices(room, "--echo-cancel")
        assert on["on"] and on["error"] is None, on
        assert (on["source_master"], on["sink_master"]) == ("person_mouth", "robot_speaker")
        assert room._pactl("get-default-source") == on["source"]
        assert room._pactl("get-default-sink") == on["sink"]
        again = _devices(room, "--echo-cancel")
        assert again["source_master"] == "person_mouth"
        modules = room._pactl("list", "short", "modules")
        assert modules.count("module-echo-cancel") == 1, modules
        off = _devices(room, "--no-echo-cancel")
        assert not off["on"]
        assert "module-echo-cancel" not in room._pactl("list", "short", "modules")

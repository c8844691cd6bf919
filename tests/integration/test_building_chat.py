"""`krr-assistant chat` on the building: a typed request for a building room and person served.

Real plingo and the real dialog solver. The flat dialog over the default people's 180 requests
takes minutes to solve, so the test is slow; where `chat` has ``--dialog`` (the scaled manager
of issue 16) it uses it with the 50-people file and a person only that file names.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

import sim_world

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
BUILDING = Path(sim_world.__file__).resolve().parent / "maps" / "building.toml"
PEOPLE = ROOT / "examples" / "building-people.lp"


def _chat(*args: str, text: str, timeout: float) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "assistant.cli", "chat", *args], input=text,
                          capture_output=True, text=True, timeout=timeout, check=False)


@pytest.mark.timeout(1300)
def test_a_typed_request_for_a_building_room_is_served(tmp_path: Path) -> None:
    helptext = _chat("--help", text="", timeout=60).stdout
    if "--dialog" in helptext:
        people = ["--dialog", "scaled", "--kb", str(PEOPLE)]
        request, served = ("a tea for zainab to office twenty five",
                           "I will deliver a tea to room twenty five for Zainab")
    else:
        people = []
        request, served = ("a soda for john to office twenty seven",
                           "I will deliver a soda to room twenty seven for John")
    out = _chat("--map", str(BUILDING), *people, "--once", "--state-dir", str(tmp_path),
                text=request + "\n" + "yes\n" * 25, timeout=1200)
    assert out.returncode == 0, out.stderr[-2000:]
    lines = out.stdout.rstrip().splitlines()
    assert lines[0].startswith("[") and "dialog over" in lines[0]
    assert lines[-1].startswith("robot: " + served), lines[-6:]

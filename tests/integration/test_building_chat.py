"""`krr-assistant chat` on the building: a typed request for a building room and person served.

Real plingo and the real dialog solver: the summary-space manager (``--dialog scaled``) with the
50-people file and a person only that file names, with nothing learned (the assumed P^N).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

import sim_world

ROOT = Path(__file__).resolve().parents[2]
BUILDING = Path(sim_world.__file__).resolve().parent / "maps" / "building.toml"
PEOPLE = ROOT / "examples" / "building-people.lp"


def _chat(*args: str, text: str, timeout: float) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "assistant.cli", "chat", *args], input=text,
                          capture_output=True, text=True, timeout=timeout, check=False)


@pytest.mark.timeout(300)
def test_a_typed_request_for_a_building_room_is_served(tmp_path: Path) -> None:
    people = ["--dialog", "scaled", "--kb", str(PEOPLE)]
    request, served = ("a tea for zainab to office twenty five",
                       "I will deliver a tea to room twenty five for Zainab")
    out = _chat("--map", str(BUILDING), *people, "--once", "--state-dir", str(tmp_path),
                text=request + "\n" + "yes\n" * 25, timeout=240)
    assert out.returncode == 0, out.stderr[-2000:]
    lines = out.stdout.rstrip().splitlines()
    assert lines[0].startswith("[") and "dialog over" in lines[0]
    assert lines[-1].startswith("robot: " + served), lines[-6:]

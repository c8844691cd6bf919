"""`krr-assistant run` on the building: a typed request delivered in the pybullet building.

Real zenoh on loopback, the real pybullet simulator child on `sim_world/maps/building.toml`,
real plingo knowledge and the real dialog policy: the summary-space manager (``--dialog
scaled``) with the 50-people file, for room12's owner Emma (room12 has two owners and a low
P^N: the hard case of issue 16).
"""

from __future__ import annotations

import asyncio
import subprocess
import sys
from pathlib import Path

import pytest
from runtime_harness import Captured, RuntimeProcess, watched_bus

import sim_world
from bus.messages import Pose, TaskEvent

pytestmark = pytest.mark.sim

ROOT = Path(__file__).resolve().parents[3]
BUILDING = Path(sim_world.__file__).resolve().parent / "maps" / "building.toml"
PEOPLE = ROOT / "examples" / "building-people.lp"


PEOPLE_ARGS = ["--dialog", "scaled", "--kb", str(PEOPLE)]


@pytest.mark.timeout(600)
def test_a_typed_request_is_delivered_in_the_pybullet_building(tmp_path: Path) -> None:
    script = tmp_path / "script.txt"
    # room12 is past ba2 in corridor A: a route through two blocking areas
    script.write_text("a coffee for emma to office twelve\n" + "yes\n" * 12)

    # What the robot knows of the building's navigation, learned first (`learn`, as a user
    # would), so that the run solves its dialog policy once and does no idle learning.
    state = tmp_path / "state"
    subprocess.run([sys.executable, "-m", "assistant.cli", "learn", "--map", str(BUILDING),
                    "--episodes", "300", "--state-dir", str(state)],
                   check=True, capture_output=True, timeout=300)

    async def main() -> tuple[int, Captured, RuntimeProcess]:
        async with watched_bus() as (port, got, _hub):
            rt = RuntimeProcess(["--script", str(script), "--map", str(BUILDING),
                                 "--no-learn", *PEOPLE_ARGS], port, state)
            await rt.start()
            rc = await rt.wait(timeout=400)
        return rc, got, rt

    rc, got, rt = asyncio.run(main())
    assert rc == 0, rt.stderr.decode()[-2000:]
    outcomes = [d for d in rt.lines if d.get("event") == "outcome"]
    assert len(outcomes) == 1, rt.lines[-10:]
    assert outcomes[0]["state"] == "done", outcomes
    states = [t.state for t in got.of("task") if isinstance(t, TaskEvent)]
    assert "navigating" in states and states[-1] == "done"
    poses = [p for p in got.of("pose") if isinstance(p, Pose)]
    anchor = (42, 13)  # room12's anchor cell, just inside its door
    assert any(abs(p.cell[0] - anchor[0]) + abs(p.cell[1] - anchor[1]) <= 1 for p in poses), \
        "the robot never reached room12"

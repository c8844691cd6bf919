"""The real runtime end to end: real zenoh on loopback, the real pybullet simulator process,
real plingo knowledge, the real dialog policy; typed (scripted) input."""

from __future__ import annotations

import asyncio
import json
import signal
import sys
from pathlib import Path

import pytest
from runtime_harness import Captured, RuntimeProcess, watched_bus

from bus.messages import Belief, DialogTurn, Pose, TaskEvent

pytestmark = pytest.mark.sim


def test_scripted_delivery_runs_end_to_end_over_zenoh(tmp_path: Path) -> None:
    script = tmp_path / "script.txt"
    # a request, then enough yeses for any confirmation the policy asks (the rest are typed
    # after the delivery and answered "Sorry, I did not understand")
    script.write_text("a coke for bob to office two\n" + "yes\n" * 12)

    async def main() -> tuple[int, Captured, RuntimeProcess]:
        async with watched_bus() as (port, got, _hub):
            # A person watching: `krr-assistant monitor` joined to the same bus.
            monitor = await asyncio.create_subprocess_exec(
                sys.executable, "-m", "assistant.cli", "monitor", "--json", "--connect",
                f"tcp/127.0.0.1:{port}", "--duration", "240",
                stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.DEVNULL)
            shown: list[bytes] = []

            async def read_monitor() -> None:
                assert monitor.stdout is not None
                async for raw in monitor.stdout:
                    shown.append(raw)

            reader = asyncio.create_task(read_monitor())
            rt = RuntimeProcess(["--script", str(script)], port, tmp_path / "state")
            await rt.start()
            rc = await rt.wait(timeout=240)
            monitor.send_signal(signal.SIGINT)
            await asyncio.wait_for(monitor.wait(), 30)
            await asyncio.wait_for(reader, 30)
            rt.monitor_lines = [json.loads(x) for x in shown if x.startswith(b"{")]
        return rc, got, rt

    rc, got, rt = asyncio.run(main())
    assert rc == 0, rt.stderr.decode()[-2000:]
    outcomes = [d for d in rt.lines if d.get("event") == "outcome"]
    assert len(outcomes) == 1
    assert outcomes[0]["state"] in ("done", "failed")
    # The bus showed the whole picture: belief and dialog per turn, task lifecycle, pose.
    beliefs = got.of("belief")
    assert beliefs and all(isinstance(b, Belief) for b in beliefs)
    assert all(abs(sum(b.marginals["item"].values()) - 1.0) < 1e-6 for b in beliefs)
    assert any(isinstance(t, DialogTurn) and t.slots.get("item") == "coke"
               for t in got.of("dialog"))
    states = [t.state for t in got.of("task") if isinstance(t, TaskEvent)]
    assert states[0] == "dialog" and "navigating" in states
    assert states[-1] in ("done", "failed")
    poses = [p for p in got.of("pose") if isinstance(p, Pose)]
    assert len(poses) > 10
    # ...and `krr-assistant monitor` showed belief and pose live.
    watched = {str(d.get("schema")) for d in rt.monitor_lines}
    assert {"krr.belief/1", "krr.pose/1", "krr.task_event/1"} <= watched
    # The robot moved: its estimated pose left the shop.
    cells = {p.cell for p in poses}
    assert len(cells) > 5

"""Issue 5's "done when": `krr-assistant sim` and `krr-assistant monitor`, two processes joined
by real zenoh on loopback (a test port), show the robot moving through the office."""

from __future__ import annotations

import asyncio
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from bus.config import ZenohConfig
from bus.zenoh_transport import ZenohTransport
from tests.fixtures.net import free_port

ROOT = Path(__file__).resolve().parents[2]


def cli(port: int, *args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "assistant.cli", *args, "--connect", f"tcp/127.0.0.1:{port}"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )


@pytest.mark.sim
def test_sim_and_monitor_show_the_robot_moving() -> None:
    port = free_port()

    async def scenario() -> None:
        # This test process is the hub; both commands join it as a person's would join 7447.
        async with await ZenohTransport.open(ZenohConfig.loopback(port)) as hub:
            watch = hub.watch_liveliness("krr/robot1/alive/*")
            monitor = cli(port, "monitor", "--json", "--throttle", "0", "--no-liveliness",
                          "--key", "krr/robot1/nav/move", "--count", "3")
            sim = None
            try:
                assert await hub.wait_for_subscribers("krr/robot1/nav/move", 30)
                sim = cli(port, "sim", "--demo", "--sim-time", "30")
                seen = {(await watch.recv(60)).key for _ in range(2)}
                assert seen == {"krr/robot1/alive/sim", "krr/robot1/alive/nav"}
                out, err = await asyncio.wait_for(asyncio.to_thread(monitor.communicate), 120)
                assert monitor.returncode == 0, err
                moves = [json.loads(line) for line in out.splitlines()]
                assert len(moves) == 3
                assert all(m["schema"] == "krr.move_result/1" for m in moves)
                assert any(m["start"] != m["end"] for m in moves)  # the robot changed cells
                assert moves[0]["end"] == moves[1]["start"]
            finally:
                for proc in (monitor, sim):
                    if proc is not None:
                        proc.kill()
                        proc.wait()

    asyncio.run(asyncio.wait_for(scenario(), 180))

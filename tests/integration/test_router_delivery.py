"""More than one machine, on loopback: `router`, `sim`, `run` and `monitor` as four processes,
the last three zenoh clients of the router, complete a delivery (real zenoh, real pybullet)."""

from __future__ import annotations

import asyncio
import json
import os
import signal
import sys
from pathlib import Path

import pytest

from tests.fixtures.net import free_port

pytestmark = [pytest.mark.sim, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONUNBUFFERED": "1"}


async def start(*args: str) -> asyncio.subprocess.Process:
    return await asyncio.create_subprocess_exec(
        sys.executable, "-m", "assistant.cli", *args, stdin=asyncio.subprocess.DEVNULL,
        stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE, env=ENV, cwd=ROOT)


def test_router_sim_run_and_monitor_as_clients_complete_a_delivery(tmp_path: Path) -> None:
    script = tmp_path / "script.txt"
    script.write_text("a coke for bob to office two\n" + "yes\n" * 12)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    join = ("--connect", endpoint, "--client")
    procs: list[asyncio.subprocess.Process] = []

    async def scenario() -> tuple[list[dict[str, object]], list[dict[str, object]], int]:
        router = await start("router", "--listen", endpoint, "--json")
        procs.append(router)
        assert router.stdout is not None
        ready = await asyncio.wait_for(router.stdout.readline(), 30)
        assert json.loads(ready)["event"] == "ready"
        monitor = await start("monitor", *join, "--json", "--throttle", "0", "--no-liveliness",
                              "--key", "krr/robot1/task")
        sim = await start("sim", *join)
        procs.extend([monitor, sim])
        rt = await start("run", *join, "--no-sim", "--json", "--tts", "none", "--state-dir",
                         str(tmp_path / "state"), "--script", str(script))
        procs.append(rt)
        assert rt.stdout is not None and monitor.stdout is not None
        out = await asyncio.wait_for(rt.stdout.read(), 300)
        rc = await asyncio.wait_for(rt.wait(), 30)
        lines = [json.loads(x) for x in out.splitlines() if x.startswith(b"{")]
        # The monitor saw the delivery's task events through the router, to the last one.
        seen: list[dict[str, object]] = []
        while not any(d.get("state") in ("done", "failed") for d in seen):
            raw = await asyncio.wait_for(monitor.stdout.readline(), 30)
            assert raw, "the monitor's output ended"
            seen.append(json.loads(raw))
        return lines, seen, rc

    async def main() -> tuple[list[dict[str, object]], list[dict[str, object]], int]:
        try:
            return await asyncio.wait_for(scenario(), 400)
        finally:
            for proc in reversed(procs):
                if proc.returncode is None:
                    proc.send_signal(signal.SIGINT)
            for proc in reversed(procs):
                try:
                    await asyncio.wait_for(proc.wait(), 20)
                except TimeoutError:
                    proc.kill()
                    await proc.wait()

    lines, seen, rc = asyncio.run(main())
    assert rc == 0, lines[-5:]
    outcomes = [d for d in lines if d.get("event") == "outcome"]
    assert len(outcomes) == 1 and outcomes[0]["state"] in ("done", "failed")
    states = [d["state"] for d in seen]
    assert states[0] == "dialog" and "navigating" in states

"""`run --ros2` drives a ROS 2 robot: navigation over /scan, /odom and /cmd_vel only.

The robot (`sim --ros2 --realtime`) runs under another ``--robot`` id than the runtime, so no
simulator key of ours can carry the legs: the runtime's EKF and
navigation steer it over ROS 2 only, and the delivery completes. The runtime's own keys
(pose, nav/result, task...) stay.
"""

from __future__ import annotations

import asyncio
import contextlib
import signal
import sys
from pathlib import Path

import pytest
from runtime_harness import Captured, RuntimeProcess, TruthfulPerson, is_line, watched_bus

from bus.messages import NavResult, Pose, TaskEvent
from bus.protocols import Transport
from sim_world.office_map import load_map
from speech.phrases import request_sentence

pytestmark = pytest.mark.sim

TRUTH = ("coke", "room4", "bob")
"""room4 is three cells from the shop: a short leg each way in real time."""
ROBOT_ARGS = ["--no-learn", "--br", "0"]


async def _sim_keys(hub: Transport, into: list[str], stop: asyncio.Event) -> None:
    """Every key published under the runtime's robot's simulator and command keys."""
    subs = [hub.subscribe_raw("krr/robot1/sim/**"), hub.subscribe_raw("krr/robot1/cmd_vel")]

    async def drain(sub: object) -> None:
        async for key, _ in sub:  # type: ignore[attr-defined]
            into.append(key)

    drains = [asyncio.create_task(drain(s)) for s in subs]
    await stop.wait()
    for s in subs:
        await s.close()
    await asyncio.gather(*drains)


async def _delivery(port: int, got: Captured, hub: Transport, tmp: Path) -> None:
    stop = asyncio.Event()
    leaked: list[str] = []
    spy = asyncio.create_task(_sim_keys(hub, leaked, stop))
    rt = RuntimeProcess(["--ros2", *ROBOT_ARGS], port, tmp / "state")
    await rt.start(stdin=True)
    try:
        await rt.wait_event(lambda d: str(d.get("text", "")).startswith("ready"), 180)
        seen = len(rt.lines)
        person = asyncio.create_task(TruthfulPerson(rt, TRUTH).run(start=seen))
        try:
            await rt.send(request_sentence(*TRUTH))
            outcome = await rt.wait_line(is_line("outcome", task_id="d1"), 240, start=seen)
        finally:
            person.cancel()
        assert outcome["state"] == "done" and outcome["fulfilled"], outcome
        await rt.close_stdin()
        assert await rt.wait(60) == 0, rt.stderr.decode()[-2000:]
    finally:
        if rt.proc is not None and rt.proc.returncode is None:
            rt.proc.kill()
        stop.set()
        await spy
    assert leaked == []  # nothing on krr/robot1/sim/* nor cmd_vel: steering went over ROS 2
    legs = [r for r in got.of("nav/result") if isinstance(r, NavResult)]
    assert [r.success for r in legs] == [True, True]
    office = load_map(None)
    assert legs[0].cell == office.region("room4").anchor
    assert legs[1].cell == office.shop.anchor
    poses = [p for p in got.of("pose") if isinstance(p, Pose)]
    assert {office.region("room4").anchor, office.shop.anchor} <= {p.cell for p in poses}
    states = [t.state for t in got.of("task") if isinstance(t, TaskEvent)]
    assert "navigating" in states and states[-1] == "done"


def test_run_ros2_drives_sim_ros2_under_another_robot_id(tmp_path: Path) -> None:
    async def main() -> None:
        async with watched_bus() as (port, got, hub):
            sim = await asyncio.create_subprocess_exec(
                sys.executable, "-m", "assistant.cli", "sim", "--ros2", "--realtime",
                "--robot", "other", "--br", "0", "--connect", f"tcp/127.0.0.1:{port}",
                stdin=asyncio.subprocess.DEVNULL, stdout=asyncio.subprocess.DEVNULL)
            try:
                await _delivery(port, got, hub, tmp_path)
            finally:
                with contextlib.suppress(ProcessLookupError):
                    sim.send_signal(signal.SIGINT)
                try:
                    await asyncio.wait_for(sim.wait(), 20)
                except TimeoutError:
                    sim.kill()
                    await sim.wait()

    asyncio.run(main())

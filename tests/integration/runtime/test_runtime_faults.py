"""Faults through the real runtime: the simulator dies mid-delivery; bad bus requests."""

from __future__ import annotations

import asyncio
import json
import os
import signal
from pathlib import Path

import pytest
from runtime_harness import Captured, RuntimeProcess, free_port, open_hub, watched_bus

from bus.messages import DeliveryRequest, ErrorReply, TaskEvent

pytestmark = pytest.mark.sim


async def answer_yes(rt: RuntimeProcess) -> None:
    """A patient person: answers every question of the robot with "yes"."""
    seen = 0
    while True:
        await asyncio.sleep(0.05)
        for doc in rt.lines[seen:]:
            if doc.get("event") == "say" and str(doc.get("text", "")).endswith("?"):
                await rt.send("yes")
        seen = len(rt.lines)


async def wait_line(rt: RuntimeProcess, pred: object, timeout: float) -> dict[str, object]:
    """Wait until some output line (already seen or new) satisfies `pred`."""
    async def find() -> dict[str, object]:
        while True:
            for doc in rt.lines:
                if pred(doc):  # type: ignore[operator]
                    return doc
            await asyncio.sleep(0.05)
    return await asyncio.wait_for(find(), timeout)


def test_simulator_death_interrupts_then_the_delivery_resumes(tmp_path: Path) -> None:
    async def main() -> tuple[int, Captured, RuntimeProcess]:
        async with watched_bus() as (port, got, _hub):
            rt = RuntimeProcess([], port, tmp_path / "state")
            await rt.start(stdin=True)
            try:
                first = await rt.wait_event(lambda d: d.get("event") == "sim", 60)
            except TimeoutError:
                raise AssertionError(f"no sim event: {rt.lines}") from None
            await rt.wait_event(lambda d: str(d.get("text", "")).startswith("ready"), 120)
            answers = asyncio.create_task(answer_yes(rt))
            await rt.send("a coke for bob to office two")
            # Kill the simulator while the robot is driving.
            for _ in range(1200):
                if any(isinstance(t, TaskEvent) and t.state == "navigating"
                       for t in got.of("task")):
                    break
                await asyncio.sleep(0.05)
            os.kill(first["pid"], signal.SIGKILL)
            await wait_line(rt, lambda d: d.get("event") == "warning"
                            and "interrupted" in d.get("text", ""), 30)
            await wait_line(rt, lambda d: d.get("event") == "sim"
                            and d.get("pid") != first["pid"], 60)
            await wait_line(rt, lambda d: d.get("event") == "outcome", 240)
            answers.cancel()
            await rt.close_stdin()
            rc = await rt.wait(timeout=60)
        return rc, got, rt

    rc, got, rt = asyncio.run(main())
    assert rc == 0, rt.stderr.decode()[-2000:]
    states = [t.state for t in got.of("task") if isinstance(t, TaskEvent)]
    assert "interrupted" in states
    after = states[states.index("interrupted"):]
    assert "navigating" in after  # the leg was driven again once the simulator came back
    outcome = next(d for d in rt.lines if d.get("event") == "outcome")
    assert outcome["state"] == "done"


def test_bad_bus_requests_get_an_error_reply_and_the_runtime_keeps_serving(
        tmp_path: Path) -> None:
    async def main() -> tuple[int, Captured, RuntimeProcess]:
        async with watched_bus() as (port, got, hub):
            rt = RuntimeProcess(["--no-learn"], port, tmp_path / "state")
            await rt.start(stdin=True)
            await rt.wait_event(lambda d: str(d.get("text", "")).startswith("ready"), 120)
            key = "krr/robot1/request"
            await hub.publish_raw(key, b"{not json")
            await hub.publish_raw(key, json.dumps({"schema": "krr.delivery_request/1",
                                                   "stamp": 0.0}).encode())
            await hub.publish(key, DeliveryRequest(stamp=0.0, text="what a nice day",
                                                   request_id="r3"))
            for _ in range(200):
                if len(got.of("request/error")) >= 3:
                    break
                await asyncio.sleep(0.05)
            # Still serving: a typed request after the bad ones starts a dialog.
            await rt.send("")
            await rt.send("blah blah")
            await rt.wait_event(lambda d: "did not understand" in d.get("text", ""), 30)
            await rt.close_stdin()
            rc = await rt.wait(timeout=60)
        return rc, got, rt

    rc, got, rt = asyncio.run(main())
    assert rc == 0, rt.stderr.decode()[-2000:]
    errors = [e for e in got.of("request/error") if isinstance(e, ErrorReply)]
    assert len(errors) == 3
    assert "bad request payload" in errors[0].message
    assert "not understood" in errors[2].message and errors[2].request_id == "r3"


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


def test_ctrl_c_stops_everything_and_a_killed_runtime_leaves_no_simulator(
        tmp_path: Path) -> None:
    async def main() -> tuple[int, float, list[int]]:
        port = free_port()
        async with await open_hub(port):
            rt = RuntimeProcess(["--sim", "bullet", "--no-learn"], port, tmp_path / "state")
            await rt.start(stdin=True)
            sim = await rt.wait_event(lambda d: d.get("event") == "sim", 120)
            await rt.wait_event(lambda d: str(d.get("text", "")).startswith("ready"), 180)
            t0 = asyncio.get_running_loop().time()
            rt.interrupt()  # Ctrl-C
            rc = await rt.wait(timeout=30)
            took = asyncio.get_running_loop().time() - t0
            pids = [int(sim["pid"])]
            # SIGKILL (no shutdown path at all): the simulator still goes with it.
            rt2 = RuntimeProcess(["--no-learn"], port, tmp_path / "state")
            await rt2.start(stdin=True)
            sim2 = await rt2.wait_event(lambda d: d.get("event") == "sim", 120)
            await rt2.wait_event(lambda d: str(d.get("text", "")).startswith("ready"), 180)
            assert rt2.proc is not None
            os.kill(rt2.proc.pid, signal.SIGKILL)
            await rt2.wait(timeout=30)
            pids.append(int(sim2["pid"]))
            for _ in range(100):
                if not any(_alive(p) for p in pids):
                    break
                await asyncio.sleep(0.05)
        return rc, took, pids

    rc, took, pids = asyncio.run(main())
    print(f"Ctrl-C to exit: {took:.2f} s")
    assert rc in (0, 130)
    assert not any(_alive(p) for p in pids)

"""Faults through the real runtime: the simulator dies mid-delivery; bad bus requests."""

from __future__ import annotations

import asyncio
import json
import os
import signal
from pathlib import Path

import pytest
from runtime_harness import (
    Captured,
    RuntimeProcess,
    TruthfulPerson,
    free_port,
    open_hub,
    watched_bus,
)

from bus.messages import DeliveryRequest, ErrorReply, TaskEvent

pytestmark = pytest.mark.sim

TRUTH = ("coke", "room2", "bob")


def _states(tasks: list[object]) -> list[str]:
    return [t.state for t in tasks if isinstance(t, TaskEvent)]


def test_simulator_death_interrupts_then_the_delivery_resumes(tmp_path: Path) -> None:
    async def main() -> tuple[int, Captured, RuntimeProcess]:
        async with watched_bus() as (port, got, _hub):
            rt = RuntimeProcess([], port, tmp_path / "state")
            await rt.start(stdin=True)
            first = await rt.wait_line(lambda d: d.get("event") == "sim", 60)
            await rt.wait_line(lambda d: str(d.get("text", "")).startswith("ready"), 120)
            person = TruthfulPerson(rt, TRUTH)
            answers = asyncio.create_task(person.run(len(rt.lines)))
            await rt.send(person.person.request())
            # Kill the simulator while the robot is driving.
            await got.wait_for("task", lambda ts: "navigating" in _states(ts), 60)
            os.kill(first["pid"], signal.SIGKILL)
            await got.wait_for("task", lambda ts: "interrupted" in _states(ts), 30)
            await rt.wait_line(lambda d: d.get("event") == "sim"
                               and d.get("pid") != first["pid"], 60)
            await got.wait_for("task", lambda ts: "done" in _states(ts), 240)
            answers.cancel()
            await rt.close_stdin()
            rc = await rt.wait(timeout=60)
        return rc, got, rt

    rc, got, rt = asyncio.run(main())
    assert rc == 0, rt.stderr.decode()[-2000:]
    states = _states(got.of("task"))
    assert "interrupted" in states
    after = states[states.index("interrupted"):]
    assert "navigating" in after  # the leg was driven again once the simulator came back
    assert "done" in after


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
            await got.wait_for("request/error", lambda es: len(es) >= 3, 10)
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


async def process_gone(pid: int, timeout: float) -> None:
    """Return once process `pid` (not necessarily a child of ours) has exited.

    Raises:
        TimeoutError: it still runs after `timeout` seconds.
    """
    try:
        fd = os.pidfd_open(pid)  # readable once the process has exited
    except ProcessLookupError:
        return
    loop = asyncio.get_running_loop()
    exited = loop.create_future()
    loop.add_reader(fd, lambda: exited.done() or exited.set_result(None))
    try:
        await asyncio.wait_for(exited, timeout)
    except TimeoutError:
        raise TimeoutError(f"process {pid} still runs after {timeout} s") from None
    finally:
        loop.remove_reader(fd)
        os.close(fd)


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
            await asyncio.gather(*(process_gone(p, 5) for p in pids))
        return rc, took, pids

    rc, took, pids = asyncio.run(main())
    print(f"Ctrl-C to exit: {took:.2f} s")
    assert rc in (0, 130)
    assert not any(_alive(p) for p in pids)

"""`krr-assistant monitor` as a person runs it, against a real zenoh bus on a test port."""

from __future__ import annotations

import asyncio
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

from bus.config import ZenohConfig
from bus.keys import Keys
from bus.messages import Belief, Request, RequestProbability, TaskEvent, TaskState
from bus.zenoh_transport import ZenohTransport
from tests.fixtures.net import free_port

K = Keys()
ROOT = Path(__file__).resolve().parents[2]
REQ = Request(item="coke", room="room2", person="bob")
BELIEF = Belief(stamp=1.0, task_id="d1", turn=1, marginals={"item": {"coke": 0.9}},
                top=(RequestProbability(request=REQ, probability=0.5),), entropy=1.0)
TASK = TaskEvent(stamp=2.0, task_id="d1", state=TaskState.SERVING, request=REQ, progress=0.25)


def monitor(port: int, *args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "assistant.cli", "monitor", "--connect",
         f"tcp/127.0.0.1:{port}", *args],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )


async def line(proc: subprocess.Popen[str]) -> str:
    assert proc.stdout is not None
    text = await asyncio.wait_for(asyncio.to_thread(proc.stdout.readline), 20)
    assert text, f"monitor exited: {proc.poll()} {proc.stderr.read() if proc.stderr else ''}"
    return text.rstrip("\n")


async def exit_code(proc: subprocess.Popen[str]) -> int:
    return await asyncio.wait_for(asyncio.to_thread(proc.wait), 20)


def test_monitor_json_lines_and_count() -> None:
    port = free_port()

    async def scenario() -> None:
        async with await ZenohTransport.open(ZenohConfig.loopback(port)) as bus:
            proc = monitor(port, "--json", "--count", "2", "--no-liveliness")
            try:
                assert await bus.wait_for_subscribers(K.belief, 20)
                await bus.publish(K.belief, BELIEF)
                await bus.publish(K.task, TASK)
                first, second = json.loads(await line(proc)), json.loads(await line(proc))
                assert first["key"] == K.belief and first["schema"] == "krr.belief/1"
                assert second["state"] == "serving" and second["request"]["room"] == "room2"
                assert await exit_code(proc) == 0
            finally:
                proc.kill()
                proc.wait()

    asyncio.run(asyncio.wait_for(scenario(), 60))


def test_monitor_prose_liveliness_and_ctrl_c() -> None:
    port = free_port()

    async def scenario() -> None:
        async with await ZenohTransport.open(ZenohConfig.loopback(port)) as bus:
            await bus.declare_token(K.alive("sim"))
            proc = monitor(port, "--robot", "robot1")
            try:
                assert "sim alive" in await line(proc)
                assert await bus.wait_for_subscribers(K.belief, 20)
                await bus.publish(K.belief, BELIEF)
                text = await line(proc)
                assert "belief" in text and "coke" in text and "█" in text
                proc.send_signal(signal.SIGINT)
                assert await exit_code(proc) == 0
            finally:
                proc.kill()
                proc.wait()

    asyncio.run(asyncio.wait_for(scenario(), 60))

"""A simulator-like process that holds the hub dies and comes back: the others notice both."""

from __future__ import annotations

import asyncio
import os
import subprocess
import sys
from pathlib import Path

from bus.config import ZenohConfig
from bus.keys import Keys
from bus.messages import CmdVel
from bus.protocols import LivelinessEvent
from bus.zenoh_transport import ZenohTransport
from tests.fixtures.net import free_port

K = Keys()
ROOT = Path(__file__).resolve().parents[2]
T = 15.0

# The child takes the hub port (it starts first), holds a token and echoes cmd_vel to stdout.
CHILD = """
import asyncio, sys
from bus.config import ZenohConfig
from bus.keys import Keys
from bus.zenoh_transport import ZenohTransport
async def main(port):
    k = Keys()
    async with await ZenohTransport.open(ZenohConfig.loopback(port)) as bus:
        sub = bus.subscribe(k.cmd_vel)
        await bus.declare_token(k.alive("sim"))
        print(bus.role, flush=True)
        async for key, msg in sub:
            print(msg.v, flush=True)
asyncio.run(main(int(sys.argv[1])))
"""


def spawn(port: int) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-c", CHILD, str(port)], stdout=subprocess.PIPE,
                            text=True, cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})


async def read_line(proc: subprocess.Popen[str]) -> str:
    assert proc.stdout is not None
    line = await asyncio.wait_for(asyncio.to_thread(proc.stdout.readline), T)
    assert line, f"child exited with {proc.poll()}"
    return line.strip()


def test_hub_process_killed_and_restarted() -> None:
    port = free_port()
    alive, gone = LivelinessEvent(K.alive("sim"), True), LivelinessEvent(K.alive("sim"), False)

    async def scenario() -> None:
        first = spawn(port)
        second: subprocess.Popen[str] | None = None
        try:
            assert await read_line(first) == "hub"
            async with await ZenohTransport.open(ZenohConfig.loopback(port)) as runtime:
                assert runtime.role == "member"
                watch = runtime.watch_liveliness(K.alive("sim"))
                assert await watch.recv(T) == alive
                first.kill()
                assert await watch.recv(T) == gone

                second = spawn(port)
                assert await read_line(second) == "hub"  # the port was free again
                assert await watch.recv(T) == alive  # the runtime re-joined the new hub
                assert await runtime.wait_for_subscribers(K.cmd_vel, T)
                await runtime.publish(K.cmd_vel, CmdVel(stamp=0.0, v=0.25, omega=0.0))
                assert await read_line(second) == "0.25"
        finally:
            for proc in (first, second):
                if proc is not None:
                    proc.kill()
                    proc.wait()

    asyncio.run(asyncio.wait_for(scenario(), 60))

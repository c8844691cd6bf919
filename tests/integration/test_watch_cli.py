"""`monitor --foxglove/--record` and `replay` as a person runs them, on real zenoh (a test port):
a taken port, a recorder stopped by SIGTERM and one killed outright, replay of a cut file."""

from __future__ import annotations

import asyncio
import json
import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from assistant.watch.recording import read_recording
from bus.config import ZenohConfig
from bus.keys import Keys
from bus.messages import Pose
from bus.zenoh_transport import ZenohTransport
from tests.fixtures.net import free_port

K = Keys()
ROOT = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


def cli(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "assistant.cli", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
                            env=ENV)


def test_a_taken_port_is_one_line_and_exit_2() -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        proc = cli("monitor", "--foxglove", "--port", str(port), "--connect",
                   f"tcp/127.0.0.1:{free_port()}")
        _out, err = proc.communicate(timeout=60)
    assert proc.returncode == 2
    assert err.strip().splitlines() == [
        f"krr-assistant monitor: error: cannot serve the live view on 127.0.0.1:{port}: in use"]


async def record_poses(path: Path, n: int, stop_with: signal.Signals) -> int:
    port = free_port()
    async with await ZenohTransport.open(ZenohConfig.loopback(port)) as bus:
        proc = cli("monitor", "--record", str(path), "--json", "--connect",
                   f"tcp/127.0.0.1:{port}")
        try:
            assert proc.stdout is not None
            ready = await asyncio.wait_for(asyncio.to_thread(proc.stdout.readline), 30)
            assert json.loads(ready)["event"] == "ready"
            assert await bus.wait_for_subscribers(K.pose, 20)
            for i in range(n):
                await bus.publish(K.pose, Pose(stamp=i * 0.05, x=1.0, y=1.0, theta=0.0,
                                               cell=(2, 2)))
            # A recorder closes a chunk every second: wait until the samples are on disk.
            await asyncio.wait_for(_until_recoverable(path, n), 30)
            proc.send_signal(stop_with)
            await asyncio.wait_for(asyncio.to_thread(proc.wait), 30)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        return proc.returncode


async def _until_recoverable(path: Path, n: int) -> None:
    while True:
        try:
            if len(read_recording(path).samples) >= n:
                return
        except Exception:
            pass
        await asyncio.sleep(0.2)


def test_sigterm_closes_the_recording_cleanly(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    rc = asyncio.run(asyncio.wait_for(record_poses(path, 50, signal.SIGTERM), 90))
    assert rc == 0
    rec = read_recording(path)
    assert rec.complete and rec.counts() == {K.pose: 50}


def test_a_killed_recorder_leaves_a_file_replay_recovers(tmp_path: Path) -> None:
    path = tmp_path / "killed.mcap"
    rc = asyncio.run(asyncio.wait_for(record_poses(path, 50, signal.SIGKILL), 90))
    assert rc == -signal.SIGKILL
    rec = read_recording(path)
    assert not rec.complete and rec.counts() == {K.pose: 50}
    port = f"tcp/127.0.0.1:{free_port()}"
    refused = cli("replay", str(path), "--connect", port)
    _out, err = refused.communicate(timeout=60)
    assert refused.returncode == 2
    line, = err.strip().splitlines()
    assert "is truncated" in line and f"{len(rec.samples)} samples" in line
    assert "--recover" in line
    ok = cli("replay", str(path), "--recover", "--speed", "0", "--wait", "0", "--json",
             "--connect", port)
    out, err = ok.communicate(timeout=60)
    assert ok.returncode == 0, err
    assert json.loads(out.splitlines()[-1])["sent"] == len(rec.samples)


def test_replay_of_a_foreign_file_is_one_line_and_exit_2(tmp_path: Path) -> None:
    path = tmp_path / "photo.mcap"
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(200))
    proc = cli("replay", str(path))
    _out, err = proc.communicate(timeout=60)
    assert proc.returncode == 2
    assert err.strip().splitlines() == [
        f"krr-assistant replay: error: {path}: not an MCAP file"]


@pytest.mark.sim
def test_sim_record_writes_the_run_beside_the_simulator(tmp_path: Path) -> None:
    path = tmp_path / "sim.mcap"
    port = free_port()

    async def scenario() -> dict[str, int]:
        counted: dict[str, int] = {}
        async with await ZenohTransport.open(ZenohConfig.loopback(port)) as hub:
            sub = hub.subscribe_raw("krr/robot1/sim/**", maxsize=100_000)
            sim = cli("sim", "--sim-time", "5", "--record", str(path), "--connect",
                      f"tcp/127.0.0.1:{port}")
            _out, err = await asyncio.wait_for(asyncio.to_thread(sim.communicate), 120)
            assert sim.returncode == 0, err
            for key, _payload in sub.take_ready():
                counted[key] = counted.get(key, 0) + 1
        return counted

    counted = asyncio.run(asyncio.wait_for(scenario(), 150))
    rec = read_recording(path, "krr/robot1/sim/**")
    assert rec.complete
    assert {"krr/robot1/sim/clock", "krr/robot1/sim/scan", "krr/robot1/sim/truth"} <= set(
        rec.counts())
    # The recorder joined before the simulator: it has at least what this process saw.
    assert all(rec.counts().get(k, 0) >= n for k, n in counted.items())

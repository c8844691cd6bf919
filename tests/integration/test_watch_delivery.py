"""Issue 15's "done when" for the live view, the recording and the replay, on one real delivery.

Real zenoh on loopback (a test port), the real runtime and pybullet simulator, `monitor
--foxglove --record` as a separate process, a websocket client speaking ``foxglove.sdk.v1``, a
zenoh subscriber in this process counting every sample, the recording read back with the
`mcap` package, and `replay` of it seen by a plain zenoh subscriber on a fresh bus.
"""

from __future__ import annotations

import asyncio
import json
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

import pytest
import websockets
import zenoh
from mcap.reader import make_reader

from assistant.watch.recording import read_recording
from bus.config import ZenohConfig
from bus.zenoh_transport import ZenohTransport
from tests.fixtures.net import free_port

pytestmark = pytest.mark.sim

ROOT = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONUNBUFFERED": "1"}
VIEW_TOPICS = {"/map", "/walkers", "/tf", "/pose", "/ekf", "/truth", "/scan", "/nav/goal",
               "/nav/result", "/belief", "/log"}


async def start(*args: str) -> asyncio.subprocess.Process:
    return await asyncio.create_subprocess_exec(
        sys.executable, "-m", "assistant.cli", *args, stdin=asyncio.subprocess.DEVNULL,
        stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE, env=ENV, cwd=ROOT)


async def json_line(proc: asyncio.subprocess.Process, timeout: float = 30) -> dict[str, Any]:
    assert proc.stdout is not None
    raw = await asyncio.wait_for(proc.stdout.readline(), timeout)
    if not raw:
        err = b"" if proc.stderr is None else await proc.stderr.read()
        raise AssertionError(f"no output line; stderr: {err.decode()[-2000:]}")
    doc: dict[str, Any] = json.loads(raw)
    return doc


class ViewClient:
    """A Foxglove websocket client: server info, advertised channels, binary messages by topic."""

    def __init__(self) -> None:
        self.info: dict[str, Any] = {}
        self.channels: dict[int, str] = {}
        self.by_sub: dict[int, str] = {}
        self.messages: dict[str, int] = {}

    async def run(self, url: str, stop: asyncio.Event) -> None:
        async with websockets.connect(url, subprotocols=["foxglove.sdk.v1"],
                                      max_size=None) as ws:
            assert ws.subprotocol == "foxglove.sdk.v1"

            async def read() -> None:
                async for frame in ws:
                    if isinstance(frame, bytes):
                        if frame[0] == 1:  # message data: op, subscription id (u32 LE), ...
                            topic = self.by_sub[int.from_bytes(frame[1:5], "little")]
                            self.messages[topic] = self.messages.get(topic, 0) + 1
                        continue
                    doc = json.loads(frame)
                    if doc["op"] == "serverInfo":
                        self.info = doc
                    elif doc["op"] == "advertise":
                        subs = []
                        for c in doc["channels"]:
                            sub_id = len(self.by_sub) + len(subs)
                            self.channels[c["id"]] = c["topic"]
                            subs.append({"id": sub_id, "channelId": c["id"]})
                            self.by_sub[sub_id] = c["topic"]
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

            reader = asyncio.create_task(read())
            await stop.wait()
            reader.cancel()


async def until_recorded(path: Path, counted: dict[str, int]) -> None:
    while read_recording(path).counts() != counted:
        await asyncio.sleep(0.5)


def test_live_view_recording_and_replay_of_a_delivery(tmp_path: Path) -> None:
    script = tmp_path / "script.txt"
    script.write_text("a coke for bob to office two\n" + "yes\n" * 12)
    record = tmp_path / "run.mcap"
    port, ws_port = free_port(), free_port()
    counted: dict[str, int] = {}
    client = ViewClient()

    async def scenario() -> dict[str, Any]:
        async with await ZenohTransport.open(ZenohConfig.loopback(port)) as hub:
            monitor = await start("monitor", "--foxglove", "--port", str(ws_port), "--record",
                                  str(record), "--json", "--connect", f"tcp/127.0.0.1:{port}")
            ready = await json_line(monitor)
            assert ready["event"] == "ready" and ready["port"] == ws_port
            assert await hub.wait_for_subscribers("krr/robot1/pose", 20)
            # This process's own count of every sample, beside the recorder's.
            sub = hub.subscribe_raw("krr/**", maxsize=1_000_000)

            async def count() -> None:
                async for key, _payload in sub:
                    counted[key] = counted.get(key, 0) + 1

            counter = asyncio.create_task(count())
            stop_view = asyncio.Event()
            viewer = asyncio.create_task(client.run(f"ws://127.0.0.1:{ws_port}", stop_view))
            rt = await start("run", "--json", "--tts", "none", "--bus-port", str(port),
                             "--state-dir", str(tmp_path / "state"), "--script", str(script))
            assert rt.stdout is not None
            out = await asyncio.wait_for(rt.stdout.read(), 240)
            rc = await asyncio.wait_for(rt.wait(), 30)
            err = b"" if rt.stderr is None else await rt.stderr.read()
            assert rc == 0, err.decode()[-2000:]
            assert any(json.loads(x).get("event") == "outcome"
                       for x in out.splitlines() if x.startswith(b"{"))
            # The publishers are gone; wait until the recorder's file (a chunk closes every
            # second) holds what this process counted, then stop it.
            await asyncio.wait_for(until_recorded(record, counted), 60)
            stop_view.set()
            await asyncio.wait_for(viewer, 10)
            monitor.send_signal(signal.SIGTERM)
            stopped = await json_line(monitor)
            assert await asyncio.wait_for(monitor.wait(), 30) == 0
            await sub.close()
            await counter
            return stopped

    stopped = asyncio.run(asyncio.wait_for(scenario(), 400))

    # The live view: server info, the channels, binary messages on pose, scan and belief.
    assert client.info.get("name") == "krr-assistant"
    assert set(client.channels.values()) >= VIEW_TOPICS
    assert not any(t.startswith("krr/") for t in client.channels.values())  # raw: file only
    for topic in ("/pose", "/scan", "/belief", "/tf", "/log", "/map"):
        assert client.messages.get(topic, 0) > 0, (topic, client.messages)

    # The recording, read back with `mcap`: every key, as many samples as were counted here.
    assert stopped["dropped"] == 0
    with record.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None  # closed cleanly
        recorded: dict[str, int] = {}
        for _schema, channel, _message in reader.iter_messages():
            if "krr.raw" in channel.metadata:
                recorded[channel.topic] = recorded.get(channel.topic, 0) + 1
        topics = {c.topic for c in summary.channels.values()}
    assert topics >= VIEW_TOPICS
    for key in ("krr/robot1/pose", "krr/robot1/sim/scan", "krr/robot1/belief",
                "krr/robot1/dialog", "krr/robot1/task", "krr/robot1/cmd_vel"):
        assert counted.get(key, 0) > 0, key
    assert recorded == counted
    assert stopped["counts"] == counted

    # Replay onto a fresh bus, seen by a plain zenoh subscriber.
    replay_port = free_port()
    seen: dict[str, int] = {}
    want = counted["krr/robot1/belief"]
    all_seen = threading.Event()
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", json.dumps([f"tcp/127.0.0.1:{replay_port}"]))
    session = zenoh.open(conf)
    try:
        def on_sample(sample: zenoh.Sample) -> None:
            key = str(sample.key_expr)
            seen[key] = seen.get(key, 0) + 1
            if seen[key] == want:
                all_seen.set()

        zsub = session.declare_subscriber("krr/robot1/belief", on_sample)
        done = subprocess.run(
            [sys.executable, "-m", "assistant.cli", "replay", str(record), "--speed", "0",
             "--key", "krr/robot1/belief", "--json", "--connect",
             f"tcp/127.0.0.1:{replay_port}"],
            capture_output=True, text=True, env=ENV, cwd=ROOT, timeout=120)
        assert done.returncode == 0, done.stderr
        assert json.loads(done.stdout.splitlines()[-1])["sent"] == want
        assert all_seen.wait(30), seen
        zsub.undeclare()
    finally:
        session.close()
    assert seen == {"krr/robot1/belief": want}

"""The bridge into a real MCAP recording (foxglove-sdk) on the in-memory bus, read back with
`mcap`; cut and foreign files; replay's ordering, window and pacing."""

from __future__ import annotations

import asyncio
import json
import math
from pathlib import Path

import pytest
from mcap.reader import make_reader

from assistant.commands.replay import replay, window
from assistant.watch.bridge import bridge
from assistant.watch.foxglove_view import FoxgloveView
from assistant.watch.recording import Recording, Sample, read_recording
from bus import codec
from bus.errors import BadInputError, ConfigError
from bus.keys import Keys
from bus.memory import MemoryHub, MemoryTransport
from bus.messages import Belief, Pose, Request, RequestProbability, Scan, TaskEvent, TaskState
from tests.fixtures.maps import corridor_map
from tests.fixtures.net import free_port

K = Keys()
ROOT = Path(__file__).resolve().parents[4]
T = 5.0


def messages(n: int) -> list[tuple[str, object]]:
    out: list[tuple[str, object]] = []
    for i in range(n):
        out.append((K.pose, Pose(stamp=i * 0.1, x=1.0 + i * 0.01, y=0.75, theta=0.1,
                                 cell=(2, 1), covariance=(0.01, 0, 0, 0, 0.01, 0, 0, 0, 0.001))))
        out.append((K.scan, Scan(stamp=i * 0.1, angle_min=-math.pi, angle_increment=0.0175,
                                 range_max=8.0, ranges=(2.0,) * 360)))
    out.append((K.belief, Belief(stamp=1.0, task_id="d1", turn=1,
                                 marginals={"item": {"coke": 0.9, "soda": 0.1}},
                                 top=(RequestProbability(request=Request("coke", "room1", "bob"),
                                                         probability=0.8),), entropy=0.7)))
    out.append((K.task, TaskEvent(stamp=1.0, task_id="d1", state=TaskState.DIALOG)))
    return out


class Clock:
    def __init__(self) -> None:
        self.t = 1_000_000_000_000

    def __call__(self) -> int:
        self.t += 1_000_000  # 1 ms per reading
        return self.t


async def record(path: Path, n: int, bad: bool = False) -> dict[str, int]:
    hub = MemoryHub()
    view = FoxgloveView(corridor_map(), record=path)
    try:
        async with MemoryTransport(hub) as pub, MemoryTransport(hub) as mon:
            stop = asyncio.Event()
            task = asyncio.create_task(bridge(mon, "krr/**", view, stop, clock_ns=Clock()))
            await pub.wait_for_subscribers(K.pose, T)
            for key, msg in messages(n):
                await pub.publish(key, msg)  # type: ignore[arg-type]
            if bad:
                await pub.publish_raw(K.request, b"{not json")
            await asyncio.sleep(0)
            stop.set()
            stats = await asyncio.wait_for(task, T)
    finally:
        view.close()
    assert stats.dropped == 0
    return stats.counts


def test_every_sample_is_recorded_as_sent_beside_the_view_channels(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    counts = asyncio.run(record(path, 20, bad=True))
    assert counts == {K.pose: 20, K.scan: 20, K.belief: 1, K.task: 1, K.request: 1}
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        topics = {c.topic for c in summary.channels.values()}
        raw = {}
        for _schema, channel, message in reader.iter_messages():
            if "krr.raw" in channel.metadata:
                raw.setdefault(channel.topic, []).append(message.data)
    assert {"/map", "/pose", "/ekf", "/tf", "/scan", "/belief", "/log"} <= topics
    # Lossless: the raw channel holds the bytes that were sent, the bad payload included.
    assert raw[K.request] == [b"{not json"]
    sent = [codec.encode(m) for k, m in messages(20) if k == K.pose]  # type: ignore[arg-type]
    assert raw[K.pose] == sent
    rec = read_recording(path)
    assert rec.complete and rec.counts() == counts
    assert [s.log_time for s in rec.samples] == sorted(s.log_time for s in rec.samples)
    only = read_recording(path, "krr/*/sim/**")
    assert only.counts() == {K.scan: 20}


def layout_topics() -> set[str]:
    doc = json.loads((ROOT / "config" / "foxglove-layout.json").read_text())
    named: set[str] = set()
    for config in doc["configById"].values():
        named |= set(config.get("topics", {}))
        named |= {p["value"].split(".")[0] for p in config.get("paths", [])}
        for field in ("topicPath", "topicToRender"):
            if field in config:
                named.add(config[field].split(".")[0])
    return named


def test_the_shipped_layout_shows_channels_the_view_has() -> None:
    view = FoxgloveView(corridor_map())
    try:
        assert set(view.topics) >= layout_topics()
        assert len(view.topics) == 11
    finally:
        view.close()


def test_a_cut_recording_gives_back_what_it_holds_and_says_so(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    asyncio.run(record(path, 400))
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    rec = read_recording(cut)
    assert not rec.complete
    assert 0 < len(rec.samples) <= 802
    assert "truncated" in rec.describe() and f"{len(rec.samples)} samples" in rec.describe()
    head = tmp_path / "head.mcap"
    head.write_bytes(data[:20])
    with pytest.raises(BadInputError, match="truncated before any channel"):
        read_recording(head)


def test_foreign_and_missing_files_are_bad_input(tmp_path: Path) -> None:
    text = tmp_path / "notes.mcap"
    text.write_text("hello, not a recording\n" * 10)
    with pytest.raises(BadInputError, match="not an MCAP file"):
        read_recording(text)
    with pytest.raises(BadInputError, match="no such file"):
        read_recording(tmp_path / "absent.mcap")


def test_replay_sends_in_time_order_from_the_window(tmp_path: Path) -> None:
    samples = tuple(Sample(log_time=10**9 * i // 10, key=K.pose if i % 2 else K.belief,
                           payload=json.dumps({"i": i}).encode()) for i in range(10))
    rec = Recording(tmp_path / "x.mcap", samples, True, 0, 0)
    assert [s.payload for s in window(rec, 0.45)] == [p.payload for p in samples[5:]]

    async def scenario() -> list[tuple[str, bytes]]:
        hub = MemoryHub()
        async with MemoryTransport(hub) as a, MemoryTransport(hub) as b:
            sub = b.subscribe_raw("krr/**")
            sent = await replay(a, list(samples), 0.0, asyncio.Event())
            assert sent == 10
            return [await sub.recv(T) for _ in range(10)]

    got = asyncio.run(asyncio.wait_for(scenario(), 10))
    assert got == [(s.key, s.payload) for s in samples]


def test_a_taken_port_is_one_line_naming_it() -> None:
    port = free_port()
    first = FoxgloveView(corridor_map(), serve=True, port=port)
    try:
        assert first.port == port
        with pytest.raises(ConfigError, match=f"cannot serve the live view on 127.0.0.1:{port}"
                                              ": .*in use"):
            FoxgloveView(corridor_map(), serve=True, port=port)
    finally:
        first.close()

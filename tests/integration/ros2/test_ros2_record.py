"""`monitor --record-ros2 DIR` as a person runs it: ROS 2 topics on a loopback bus into a rosbag2.

The bag is read back with rosbags (`bus.ros2.cdr.read_bag`, `bag_qos`), not by our recorder.
"""

from __future__ import annotations

import asyncio
import json
import os
import signal
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest

from assistant.watch.recorder import RecorderProcess
from bus.config import ZenohConfig
from bus.errors import BadInputError
from bus.ros2.cdr import bag_qos, read_bag
from bus.ros2.convert import BELIEF, LASER_SCAN, OCCUPANCY_GRID, TF, TWIST
from bus.ros2.node import Ros2Node
from bus.ros2.wire import LATCHED_QOS, SENSOR_QOS, Durability, KeyStyle, Reliability
from bus.zenoh_transport import ZenohTransport
from tests.fixtures.net import free_port

ROOT = Path(__file__).resolve().parents[3]
T = 20.0
UNKNOWN_KEY = "0/gizmo/acme_msgs::msg::dds_::Gizmo_/RIHS01_" + "0" * 64


def monitor(port: int, *args: str, domain: str = "0") -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "assistant.cli", "monitor", "--connect",
         f"tcp/127.0.0.1:{port}", "--json", *args],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT), "ROS_DOMAIN_ID": domain},
    )


async def json_line(proc: subprocess.Popen[str]) -> dict[str, object]:
    assert proc.stdout is not None
    text = await asyncio.wait_for(asyncio.to_thread(proc.stdout.readline), T)
    assert text, f"monitor exited: {proc.poll()} {proc.stderr.read() if proc.stderr else ''}"
    doc: dict[str, object] = json.loads(text)
    return doc


async def exit_code(proc: subprocess.Popen[str]) -> int:
    return await asyncio.wait_for(asyncio.to_thread(proc.wait), T)


def test_record_ros2_topics_into_a_rosbag2(tmp_path: Path) -> None:
    port = free_port()
    bag = tmp_path / "run_bag"
    sent = {"/map": 1, "/tf_static": 1, "/cmd_vel": 5, "/scan": 3, "/krr/belief": 2}

    async def scenario() -> None:
        async with await ZenohTransport.open(ZenohConfig.loopback(port)) as bus:
            node = await Ros2Node(bus, "robot").start()
            grid = await node.publisher("/map", OCCUPANCY_GRID, LATCHED_QOS)
            grid.publish({"header": {"frame_id": "map"}, "info": {"width": 2, "height": 1},
                          "data": [0, 100]})
            static = await node.publisher("/tf_static", TF, LATCHED_QOS)
            static.publish({"transforms": [{"child_frame_id": "laser"}]})
            cmd = await node.publisher("/cmd_vel", TWIST)
            scan = await node.publisher("/scan", LASER_SCAN, SENSOR_QOS)
            belief = await node.publisher("/krr/belief", BELIEF)
            gizmo = bus.declare_wire_publisher(UNKNOWN_KEY)
            # Before the recorder starts: only the latched topics' caches will reach it.
            proc = monitor(port, "--record-ros2", str(bag), "--count", str(sum(sent.values())))
            try:
                ready = await json_line(proc)
                assert ready["event"] == "ready" and ready["record_ros2"] == str(bag)
                assert await bus.wait_for_subscribers(cmd.key, T)
                gizmo.put(b"\x00\x01\x00\x00junk")
                for i in range(sent["/cmd_vel"]):
                    cmd.publish({"linear": {"x": 0.1 * i}})
                for _ in range(sent["/scan"]):
                    scan.publish({"header": {"frame_id": "laser"}, "range_max": 4.0,
                                  "ranges": [1.0, 2.0, 3.0]})
                for turn in range(sent["/krr/belief"]):
                    belief.publish({"task_id": "d1", "turn": turn})
                stopped = await json_line(proc)
                assert await exit_code(proc) == 0
            finally:
                proc.kill()
                proc.wait()
            await node.close()
        ros2 = stopped["ros2"]
        assert isinstance(ros2, dict)
        assert ros2["counts"] == sent
        assert ros2["skipped"] == {"unknown type: acme_msgs/msg/Gizmo": 1}

    asyncio.run(asyncio.wait_for(scenario(), 90))

    assert (bag / "metadata.yaml").is_file()
    messages = list(read_bag(bag))
    assert Counter(topic for topic, *_ in messages) == sent
    types = {topic: ros_type for topic, ros_type, *_ in messages}
    assert types == {"/map": OCCUPANCY_GRID, "/tf_static": TF, "/cmd_vel": TWIST,
                     "/scan": LASER_SCAN, "/krr/belief": BELIEF}
    twists = [m for topic, _t, _s, m in messages if topic == "/cmd_vel"]
    assert [round(m["linear"]["x"], 6) for m in twists] == [0.0, 0.1, 0.2, 0.3, 0.4]
    grid = next(m for topic, _t, _s, m in messages if topic == "/map")
    assert grid["data"].tolist() == [0, 100]
    qos = bag_qos(bag)
    assert qos["/map"][0].durability is Durability.TRANSIENT_LOCAL
    assert qos["/tf_static"][0].durability is Durability.TRANSIENT_LOCAL
    assert qos["/scan"][0].reliability is Reliability.BEST_EFFORT
    assert qos["/cmd_vel"][0].durability is Durability.VOLATILE


def test_record_ros2_bridge_keys_and_domain(tmp_path: Path) -> None:
    port = free_port()
    bag = tmp_path / "bridge_bag"

    async def scenario() -> None:
        async with await ZenohTransport.open(ZenohConfig.loopback(port)) as bus:
            robot = await Ros2Node(bus, "robot", style=KeyStyle.BRIDGE).start()
            other = await Ros2Node(bus, "elsewhere", domain=3).start()
            cmd = await robot.publisher("/cmd_vel", TWIST)
            ours = await other.publisher("/cmd_vel", TWIST)
            proc = monitor(port, "--record-ros2", str(bag), "--ros2-keys", "bridge",
                           "--ros-domain", "3", "--count", "4", domain="7")
            try:
                await json_line(proc)
                assert await bus.wait_for_subscribers(cmd.key, T)
                assert await bus.wait_for_subscribers(ours.key, T)
                for i in range(2):
                    cmd.publish({"angular": {"z": float(i)}})
                    ours.publish({"linear": {"x": float(i)}})
                await json_line(proc)
                assert await exit_code(proc) == 0
            finally:
                proc.kill()
                proc.wait()

    asyncio.run(asyncio.wait_for(scenario(), 90))
    messages = list(read_bag(bag))
    assert [t for t, *_ in messages] == ["/cmd_vel"] * 4
    assert {ty for _t, ty, *_ in messages} == {TWIST}


def test_record_ros2_closes_the_bag_on_sigterm(tmp_path: Path) -> None:
    port = free_port()
    bag = tmp_path / "cut_bag"

    async def scenario() -> dict[str, object]:
        async with await ZenohTransport.open(ZenohConfig.loopback(port)) as bus:
            node = await Ros2Node(bus, "robot").start()
            cmd = await node.publisher("/cmd_vel", TWIST)
            proc = monitor(port, "--record-ros2", str(bag))
            try:
                await json_line(proc)
                assert await bus.wait_for_subscribers(cmd.key, T)
                cmd.publish({"linear": {"x": 1.0}})
                proc.send_signal(signal.SIGTERM)
                stopped = await json_line(proc)
                assert await exit_code(proc) == 0
            finally:
                proc.kill()
                proc.wait()
            return stopped

    stopped = asyncio.run(asyncio.wait_for(scenario(), 90))
    assert (bag / "metadata.yaml").is_file()
    ros2 = stopped["ros2"]
    assert isinstance(ros2, dict)
    # Whatever arrived before the signal is in the closed bag, and nothing else.
    assert Counter(t for t, *_ in read_bag(bag)) == Counter(ros2["counts"])


def test_record_ros2_refuses_an_existing_folder(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "assistant.cli", "monitor", "--record-ros2", str(tmp_path)],
        capture_output=True, text=True, cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)},
        timeout=T, check=False)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "a rosbag2 is a new folder" in lines[0]



def test_recorder_process_writes_a_bag_beside_a_run(tmp_path: Path) -> None:
    """What `run`/`sim --record-ros2 DIR` start: a monitor child, stopped with SIGTERM."""
    port = free_port()
    bag = tmp_path / "sim_bag"
    with pytest.raises(BadInputError, match="a rosbag2 is a new folder"):
        RecorderProcess(None, "robot1", [], tmp_path)

    async def scenario() -> RecorderProcess:
        async with await ZenohTransport.open(ZenohConfig.loopback(port)) as bus:
            node = await Ros2Node(bus, "robot", domain=5).start()
            cmd = await node.publisher("/cmd_vel", TWIST)
            rec = RecorderProcess(None, "robot1", RecorderProcess.bus_args(None, [], False, port),
                                  bag, RecorderProcess.ros2_args(5, None))
            await asyncio.wait_for(asyncio.to_thread(rec.__enter__), T)
            try:
                assert await bus.wait_for_subscribers(cmd.key, T)
                cmd.publish({"linear": {"x": 1.0}})
            finally:
                await asyncio.wait_for(asyncio.to_thread(rec.__exit__, None, None, None), 40)
            return rec

    rec = asyncio.run(asyncio.wait_for(scenario(), 90))
    assert "--record" not in rec.argv and rec.argv.count("--record-ros2") == 1
    ros2 = rec.stopped["ros2"]
    assert isinstance(ros2, dict)
    assert (bag / "metadata.yaml").is_file()
    assert Counter(t for t, *_ in read_bag(bag)) == Counter(ros2["counts"])

"""`sim --ros2 --realtime` seen by an outside rmw_zenoh peer: topics, hashes, tokens, /cmd_vel.

The peer (tests/fixtures/ros2_peer.py) is written from rmw_zenoh's design and shares no code
with `bus.ros2`; type hashes are checked against rosbags' own ``hash_rihs01``.
"""

from __future__ import annotations

import json
import os
import queue
import signal
import subprocess
import sys
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import pytest
from rosbags.typesys import Stores, get_typestore

from tests.fixtures.ros2_peer import ATTACHMENT_SIZE, RosPeer, make_attachment, zenoh_router

pytestmark = pytest.mark.sim

ROOT = Path(__file__).resolve().parents[3]
T = 10.0
"""Seconds any one wait may take (generous: the machine may be loaded)."""

TOPICS = {"/scan": "sensor_msgs/msg/LaserScan", "/odom": "nav_msgs/msg/Odometry",
          "/tf": "tf2_msgs/msg/TFMessage", "/tf_static": "tf2_msgs/msg/TFMessage",
          "/map": "nav_msgs/msg/OccupancyGrid"}
TWIST = "geometry_msgs/msg/Twist"


@dataclass
class Sim:
    proc: subprocess.Popen[str]
    endpoint: str
    started: dict[str, Any]


def _first_line(stream: IO[str], timeout: float) -> str:
    """The stream's first line (read on a thread, so the wait has a timeout)."""
    out: queue.Queue[str] = queue.Queue()
    threading.Thread(target=lambda: out.put(stream.readline()), daemon=True).start()
    return out.get(timeout=timeout)


@pytest.fixture
def router() -> Iterator[str]:
    with zenoh_router() as endpoint:
        yield endpoint


@pytest.fixture
def sim(router: str) -> Iterator[Sim]:
    """`sim --ros2 --realtime` in its own process, joined to the router."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "assistant.cli", "sim", "--ros2", "--realtime", "--json",
         "--connect", router, "--robot", "rostest"],
        cwd=ROOT, env=dict(os.environ, PYTHONPATH=str(ROOT)), stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        line = _first_line(proc.stdout, 60)
        assert line, proc.communicate(timeout=15)[1]
        yield Sim(proc, router, json.loads(line))
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(15)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5)


def _odom_x(peer_msg: Any) -> float:
    return float(peer_msg.pose.pose.position.x)


def test_an_outside_peer_sees_the_robot_and_drives_it(sim: Sim) -> None:
    assert sim.started["event"] == "started" and sim.started["ros2"] == 0
    store = get_typestore(Stores.ROS2_JAZZY)
    with RosPeer(sim.endpoint, node="outside") as peer:
        # Every entity's token is up before the started line: no waiting for them.
        tokens = peer.tokens(timeout=T)
        ours = [p for p in (t.split("/") for t in tokens) if len(p) > 8 and p[8] == "krr_sim"]
        kinds = {(p[5], p[9].replace("%", "/")) for p in ours if len(p) > 9}
        assert {("MP", topic) for topic in TOPICS} <= kinds
        assert ("MS", "/cmd_vel") in kinds
        assert ("MP", "/clock") not in kinds  # real time: the epoch clock, no /clock
        assert any(p[5] == "NN" for p in ours)

        # /map was published before this peer existed: transient local brings it.
        subs = {topic: peer.subscribe(topic, ros_type,
                                      transient_local=topic in ("/map", "/tf_static"))
                for topic, ros_type in TOPICS.items()}
        for topic, ros_type in TOPICS.items():
            got = subs[topic].wait(1, T)[0]
            assert got.error is None, f"{topic}: {got.error}"
            assert got.hash == store.hash_rihs01(ros_type), topic
            assert got.attachment is not None and len(got.attachment) == ATTACHMENT_SIZE
        scan = subs["/scan"].received[0].message
        assert scan.header.frame_id == "laser" and len(scan.ranges) > 0
        assert scan.header.stamp.sec > 1_000_000_000  # real time: stamped with the epoch
        odom = subs["/odom"].received[0].message
        assert (odom.header.frame_id, odom.child_frame_id) == ("odom", "base_link")
        tf = subs["/tf"].received[0].message.transforms[0]
        assert (tf.header.frame_id, tf.child_frame_id) == ("odom", "base_link")
        static = subs["/tf_static"].received[0].message.transforms[0]
        assert (static.header.frame_id, static.child_frame_id) == ("base_link", "laser")
        grid = subs["/map"].received[0].message
        assert (grid.info.width, grid.info.height) == (30, 30)
        assert grid.info.resolution == pytest.approx(0.5)
        assert len(grid.data) == 900 and set(grid.data.tolist()) == {0, 100}

        # A late subscriber still gets /map.
        late = peer.subscribe("/map", TOPICS["/map"], transient_local=True)
        assert late.wait(1, T)[0].message.info.width == 30

        # Bad samples on /cmd_vel: dropped, one line each, the robot keeps running.
        twist_key = peer.topic_key("/cmd_vel", TWIST)
        good = peer.types.serialize(peer.make(TWIST), TWIST)
        peer.session.put(twist_key, b"\x00\x01\x00\x00zz",
                         attachment=make_attachment(1, bytes(16)))
        peer.session.put(twist_key, good)
        wrong = peer.publisher("/cmd_vel", "geometry_msgs/msg/PoseStamped")
        wrong.publish(peer.make("geometry_msgs/msg/PoseStamped"))

        # A Twist drives the robot: each one answers an odometry message, as a controller.
        cmd = peer.publisher("/cmd_vel", TWIST)
        cmd.wait_for_subscriber(T)
        forward = peer.make(TWIST, linear=peer.make("geometry_msgs/msg/Vector3", x=0.3))
        odom_sub = subs["/odom"]
        x0 = _odom_x(odom_sub.received[-1].message)
        n = len(odom_sub.received)
        moved = False
        for _ in range(200):
            cmd.publish(forward)
            n += 1
            if _odom_x(odom_sub.wait(n, T)[-1].message) - x0 > 0.05:
                moved = True
                break
        assert moved, "the robot's odometry did not move under /cmd_vel"

        # The watchdog: with no more Twists the robot stops.
        stopped = False
        for _ in range(200):
            n += 1
            if abs(odom_sub.wait(n, T)[-1].message.twist.twist.linear.x) < 1e-3:
                stopped = True
                break
        assert stopped, "the robot kept driving after /cmd_vel went quiet"

    sim.proc.send_signal(signal.SIGINT)
    out, err = sim.proc.communicate(timeout=15)
    assert sim.proc.returncode == 0, err
    assert "Traceback" not in err
    dropped = [line for line in err.splitlines() if "ros2: /cmd_vel: dropped" in line]
    assert len(dropped) == 3, err
    assert any("bad CDR" in line for line in dropped)
    assert any("no attachment" in line for line in dropped)
    assert any("type geometry_msgs/msg/PoseStamped" in line for line in dropped)
    assert json.loads(out.strip().splitlines()[-1])["event"] == "stopped"

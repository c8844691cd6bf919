"""The shipped access-control profile (config/zenoh/) on real zenoh: a `krr-assistant router`
with users and ACL rules; a "monitor" user's puts on cmd_vel, request and nav/goal never reach
the robot's processes (a plain session standing in for them, and the real simulator, whose
ground truth does not move), while a monitor still sees pose and belief."""

from __future__ import annotations

import asyncio
import json
import os
import subprocess
import sys
from pathlib import Path

from bus.config import ZenohConfig
from bus.keys import Keys
from bus.messages import (
    Belief,
    CmdVel,
    DeliveryRequest,
    NavGoal,
    Pose,
    Request,
    RequestProbability,
)
from bus.zenoh_transport import ZenohTransport
from tests.fixtures.net import free_port

K = Keys()
ROOT = Path(__file__).resolve().parents[2]
PROFILES = ROOT / "config" / "zenoh"
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}
T = 20.0
BELIEF = Belief(stamp=1.0, task_id="d1", turn=1, marginals={"item": {"coke": 0.9}},
                top=(RequestProbability(request=Request("coke", "room2", "bob"),
                                        probability=0.5),), entropy=1.0)


def cli(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "assistant.cli", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
                            env=ENV)


async def as_user(user: str, endpoint: str) -> ZenohTransport:
    return await ZenohTransport.open(ZenohConfig.from_file(PROFILES / f"{user}.json5",
                                                           [endpoint]))


def test_a_monitor_user_cannot_drive_the_robot_but_sees_it() -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = cli("router", "--zenoh-config", str(PROFILES / "router-acl.json5"), "--listen",
                 endpoint, "--json")
    monitor_cli: asyncio.subprocess.Process | None = None

    async def scenario() -> None:
        nonlocal monitor_cli
        assert router.stdout is not None
        ready = await asyncio.wait_for(asyncio.to_thread(router.stdout.readline), T)
        assert json.loads(ready)["event"] == "ready", router.stderr
        async with await as_user("robot", endpoint) as robot, \
                await as_user("monitor", endpoint) as watcher:
            # The robot's side, standing in for the simulator and the runtime: what they hear.
            heard = [robot.subscribe_raw(key) for key in (K.cmd_vel, K.request, K.nav_goal)]
            marker = robot.subscribe_raw("test/marker")
            for key in (K.cmd_vel, K.request, K.nav_goal, "test/marker"):
                assert await watcher.wait_for_subscribers(key, T), key
            # The monitor user tries to drive, to ask for a delivery and to send a goal...
            await watcher.publish(K.cmd_vel, CmdVel(stamp=0.0, v=0.5, omega=0.0))
            await watcher.publish(K.request, DeliveryRequest(stamp=0.0, text="a coke"))
            await watcher.publish(K.nav_goal, NavGoal(stamp=0.0, task_id="x", goal="room1"))
            # ...then puts a marker outside krr/** on the same link: once it arrived, anything
            # the router let through before it would have arrived too.
            await watcher.publish_raw("test/marker", b"after")
            assert await marker.recv(T) == ("test/marker", b"after")
            assert [sub.take_ready() for sub in heard] == [[], [], []]
            # (A session hears its own puts locally: the watcher subscribes only now.)
            seen = watcher.subscribe("krr/robot1/**")
            assert await robot.wait_for_subscribers(K.belief, T)
            # The robot's own puts go through, and the monitor user sees pose and belief.
            await robot.publish(K.cmd_vel, CmdVel(stamp=0.0, v=0.1, omega=0.0))
            assert (await heard[0].recv(T))[0] == K.cmd_vel
            await robot.publish(K.pose, Pose(stamp=1.0, x=1.0, y=2.0, theta=0.0, cell=(2, 4)))
            await robot.publish(K.belief, BELIEF)
            got = [await seen.recv(T) for _ in range(3)]
            assert [k for k, _ in got] == [K.cmd_vel, K.pose, K.belief]
            assert got[2][1] == BELIEF
            # `krr-assistant monitor` as the monitor user sees them too (put again and again
            # until it has printed two: it joins at a moment this process cannot see).
            monitor_cli = await asyncio.create_subprocess_exec(
                sys.executable, "-m", "assistant.cli", "monitor", "--zenoh-config",
                str(PROFILES / "monitor.json5"), "--connect", endpoint, "--json",
                "--no-liveliness", "--throttle", "0", "--count", "2", "--key",
                "krr/robot1/**", stdout=asyncio.subprocess.PIPE,
                stderr=asyncio.subprocess.PIPE, env=ENV, cwd=ROOT)
            done = asyncio.create_task(monitor_cli.communicate())
            while not done.done():
                await robot.publish(K.belief, BELIEF)
                await robot.publish(K.pose, Pose(stamp=2.0, x=1.0, y=2.0, theta=0.0,
                                                 cell=(2, 4)))
                await asyncio.wait([done], timeout=0.2)
            out, err = await done
            assert monitor_cli.returncode == 0, err.decode()
            schemas = {json.loads(line)["schema"] for line in out.decode().splitlines()}
            assert schemas == {"krr.pose/1", "krr.belief/1"}

    try:
        asyncio.run(asyncio.wait_for(scenario(), 90))
    finally:
        if monitor_cli is not None and monitor_cli.returncode is None:
            monitor_cli.kill()
        router.terminate()
        router.wait(20)


def test_a_profile_with_a_syntax_error_is_one_line_and_exit_2(tmp_path: Path) -> None:
    bad = tmp_path / "router.json5"
    bad.write_text('{ mode: "router", access_control: { enabled: true,, } ')
    proc = cli("router", "--zenoh-config", str(bad), "--listen",
               f"tcp/127.0.0.1:{free_port()}")
    _out, err = proc.communicate(timeout=60)
    assert proc.returncode == 2
    line, = err.strip().splitlines()
    assert line.startswith(f"krr-assistant router: error: zenoh config {bad}: rejected by zenoh")


def test_a_denied_drive_never_reaches_the_simulator() -> None:
    """The real `krr-assistant sim` as the robot user: the monitor user's cmd_vel leaves the
    robot where it stands (its ground truth does not move), the robot user's drives it."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = cli("router", "--zenoh-config", str(PROFILES / "router-acl.json5"), "--listen",
                 endpoint, "--json")
    sim: subprocess.Popen[str] | None = None

    async def drive(user: ZenohTransport, watcher: ZenohTransport, seconds: float
                    ) -> tuple[float, float]:
        """Put cmd_vel v=0.5 as `user` for `seconds` of sim time, each stamped with the latest
        truth (the simulator drives only with fresh commands); the truth's x before and after."""
        truth = watcher.subscribe(K.truth)
        _key, first = await truth.recv(T)
        x0, last = first.x, first
        while last.stamp - first.stamp < seconds:
            await user.publish(K.cmd_vel, CmdVel(stamp=last.stamp, v=0.5, omega=0.0))
            for _key, msg in truth.take_ready():
                last = msg
            await asyncio.sleep(0.02)
        await truth.close()
        return x0, last.x

    async def scenario() -> None:
        nonlocal sim
        assert router.stdout is not None
        ready = await asyncio.wait_for(asyncio.to_thread(router.stdout.readline), T)
        assert json.loads(ready)["event"] == "ready", router.stderr
        sim = cli("sim", "--zenoh-config", str(PROFILES / "robot.json5"), "--connect",
                  endpoint, "--realtime", "--sim-time", "60", "--json")
        async with await as_user("robot", endpoint) as robot, \
                await as_user("monitor", endpoint) as watcher:
            assert await watcher.wait_for_subscribers(K.cmd_vel, 60), "the sim never subscribed"
            before, after = await drive(watcher, watcher, 2.0)
            assert abs(after - before) < 0.01, (before, after)  # denied: it stood still
            before, after = await drive(robot, watcher, 2.0)
            assert abs(after - before) > 0.2, (before, after)  # allowed: it drove

    try:
        asyncio.run(asyncio.wait_for(scenario(), 120))
    finally:
        for proc in (sim, router):
            if proc is not None and proc.poll() is None:
                proc.terminate()
                proc.wait(20)

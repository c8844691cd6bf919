"""The monitor's lines (prose and JSON), throttling and stopping, over the in-memory bus."""

import asyncio
import io
import json

from assistant.commands.monitor import Monitor, format_line, watch
from bus.keys import Keys
from bus.memory import MemoryHub, MemoryTransport
from bus.messages import (
    Belief,
    Clock,
    CmdVel,
    DeliveryRequest,
    DialogTurn,
    ErrorReply,
    KnowledgeUpdate,
    LearnedRate,
    Move,
    MoveResult,
    NavGoal,
    NavResult,
    NavStatus,
    Odom,
    Pose,
    Request,
    RequestProbability,
    Scan,
    TaskEvent,
    TaskState,
    Truth,
    Walkers,
)
from bus.protocols import BadPayload

K = Keys()
REQ = Request(item="coke", room="room2", person="bob")
BELIEF = Belief(stamp=4.0, task_id="d1", turn=2,
                marginals={"item": {"coke": 0.8, "coffee": 0.2}, "room": {"room2": 0.5}},
                top=(RequestProbability(request=REQ, probability=0.4),), entropy=1.5)
SAMPLES = [
    (K.pose, Pose(stamp=1.0, x=1.5, y=2.5, theta=1.5708, cell=(1, 2),
                  covariance=(0.0004, 0, 0, 0, 0.0009, 0, 0, 0, 0.01)), "x=  1.500"),
    (K.belief, BELIEF, "item coke ████████·· 0.80"),
    (K.dialog, DialogTurn(stamp=4.0, task_id="d1", turn=2, heard="coke", confidence=0.9,
                          observation="values", action="confirm_item", utterance="A coke?",
                          slots={"item": "coke"}), 'heard "coke" (0.90, values item=coke)'),
    (K.task, TaskEvent(stamp=5.0, task_id="d1", state=TaskState.SERVING, request=REQ, progress=0.5),
     "task     d1 serving coke/room2/bob 50%"),
    (K.knowledge, KnowledgeUpdate(stamp=6.0, version=3, rates=(
        LearnedRate(area="ba1", success_rate=0.75, trials=20, factors={"time": "noon"}),),
        episodes=4), "knowledge v3: ba1@noon 0.75 (n=20)"),
    (K.nav_goal, NavGoal(stamp=0.0, task_id="n1", goal="room2"), "nav goal n1 -> room2"),
    (K.nav_result, NavResult(stamp=0.0, task_id="n1", success=True, steps=12, cost=12.0,
                             status=NavStatus.SUCCEEDED), "succeeded steps=12"),
    (K.nav_move, MoveResult(stamp=0.0, task_id="n1", move=Move.UP, start=(1, 1), end=(1, 1),
                            outcome="stay", blocked=True), "BLOCKED"),
    (K.cmd_vel, CmdVel(stamp=0.0, v=0.3, omega=-0.1), "v= 0.300"),
    (K.scan, Scan(stamp=0.0, angle_min=0.0, angle_increment=0.1, range_max=8.0,
                  ranges=(2.0, 0.7)), "2 beams, nearest 0.70 m"),
    (K.odom, Odom(stamp=0.0, dx=0.01, dy=0.0, dtheta=0.0), "dx=0.0100"),
    (K.truth, Truth(stamp=0.0, x=1.0, y=1.0, theta=0.0), "truth"),
    (K.walkers, Walkers(stamp=0.0, positions=((1.0, 2.0),), blocked=("ba2",)), "blocked: ba2"),
    (K.clock, Clock(stamp=9.0, step=2160), "step 2160"),
    (K.request, DeliveryRequest(stamp=0.0, text="a coke", sender="ann"), '"a coke" from ann'),
    (K.request_error, ErrorReply(stamp=0.0, about=K.request, message="missing field"),
     "about krr/robot1/request: missing field"),
]


def test_every_message_type_has_a_readable_line() -> None:
    for key, msg, expected in SAMPLES:
        line = format_line(key, msg)
        assert expected in line, line
        assert "\n" not in line and "robot1" in line
    bad = format_line(K.request, BadPayload(key=K.request, error="bad payload: x", payload=b"?"))
    assert "BAD PAYLOAD on krr/robot1/request: bad payload: x" in bad


def test_throttle_thins_streams_not_events() -> None:
    now = [0.0]
    out = io.StringIO()
    mon = Monitor(out, as_json=False, throttle=1.0, clock=lambda: now[0])
    pose = SAMPLES[0][1]
    for _ in range(3):
        mon.received((K.pose, pose))
        mon.received((K.belief, BELIEF))
    now[0] = 1.5
    mon.received((K.pose, pose))
    lines = out.getvalue().splitlines()
    assert sum("pose" in s for s in lines) == 2
    assert sum("belief" in s for s in lines) == 3


def test_json_lines_and_count_over_memory_bus() -> None:
    async def scenario() -> list[str]:
        hub = MemoryHub()
        out = io.StringIO()
        mon = Monitor(out, as_json=True, throttle=0.0, count=3)
        async with MemoryTransport(hub) as peer, MemoryTransport(hub) as mine:
            await peer.declare_token(K.alive("sim"))
            stop = asyncio.Event()
            task = asyncio.create_task(watch(mine, "krr/**", "krr/*/alive/*", mon, stop))
            assert await peer.wait_for_subscribers(K.belief, 2.0)
            await peer.publish(K.belief, BELIEF)
            await peer.publish_raw(K.request, b"{oops")
            await peer.publish(K.task, SAMPLES[3][1])
            await peer.publish(K.task, SAMPLES[3][1])  # beyond --count: not printed
            await asyncio.wait_for(task, 2.0)
        return out.getvalue().splitlines()

    lines = [json.loads(s) for s in asyncio.run(scenario())]
    assert {"key": K.alive("sim"), "alive": True} in lines
    data = [obj for obj in lines if "alive" not in obj]
    assert [obj.get("schema") for obj in data] == ["krr.belief/1", None, "krr.task_event/1"]
    assert data[0]["key"] == K.belief and data[0]["marginals"]["item"]["coke"] == 0.8
    assert data[1]["error"].startswith("bad payload: not JSON")


def test_stop_event_ends_watch() -> None:
    async def scenario() -> None:
        hub = MemoryHub()
        async with MemoryTransport(hub) as mine:
            stop = asyncio.Event()
            mon = Monitor(io.StringIO(), as_json=False, throttle=0.5)
            task = asyncio.create_task(watch(mine, "krr/**", None, mon, stop))
            await asyncio.sleep(0)
            stop.set()
            await asyncio.wait_for(task, 2.0)

    asyncio.run(scenario())


def test_closed_output_stops_the_monitor() -> None:
    class Closed(io.StringIO):
        def write(self, s: str) -> int:
            raise BrokenPipeError

    mon = Monitor(Closed(), as_json=False, throttle=0.0)
    assert mon.received((K.belief, BELIEF)) is True
    assert mon.done and mon.output_closed

"""`run --nav nav2`: every leg is a navigate_to_pose goal to an outside Nav2-style server.

The server is the independent fixture (`tests.fixtures.ros2_peer`, written from rmw_zenoh's
design without our adapter). A delivery completes with goals at the rooms' cell centres in
``map``; an aborted goal sends the delivery down its failure path (the drive home is tried)
and the runtime's log names the goal's status and Nav2's error. The runtime's own state comes
out on ROS 2 as krr_assistant_msgs.
"""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest
from runtime_harness import RuntimeProcess, deliver_typed, watched_bus

from bus.messages import TaskEvent
from sim_world.office_map import load_map
from tests.fixtures.ros2_peer import NavigateToPoseServer, RosPeer

pytestmark = pytest.mark.sim

TRUTH = ("coke", "room2", "bob")
INTERFACES = Path(__file__).parents[3] / "bus" / "ros2" / "interfaces" / "krr_assistant_msgs"





def _register_state_types(peer: RosPeer) -> None:
    """The shipped .msg files, read as a ROS 2 user's build would (nested types first)."""
    for name in ("SlotValue", "Request", "RequestProbability", "TaskEvent", "Belief",
                 "DialogTurn"):
        text = (INTERFACES / "msg" / f"{name}.msg").read_text()
        peer.types.register_msg(f"krr_assistant_msgs/msg/{name}", text)




def test_nav2_legs_complete_a_delivery_and_an_aborted_goal_fails_it(tmp_path: Path) -> None:
    office = load_map(None)

    def centre(region: str) -> tuple[float, float]:
        return office.cell_center(office.region(region).anchor)

    async def main() -> None:
        async with watched_bus() as (port, got, _hub):
            with RosPeer(f"tcp/127.0.0.1:{port}", node="nav2_stand_in") as peer:
                _register_state_types(peer)
                tasks = peer.subscribe("/krr/task", "krr_assistant_msgs/msg/TaskEvent")
                server = NavigateToPoseServer(peer, behaviour="succeed", duration_s=0.4)
                rt = RuntimeProcess(["--ros2", "--nav", "nav2", "--no-learn"], port,
                                    tmp_path / "state")
                await rt.start(stdin=True)
                try:
                    await rt.wait_event(lambda d: str(d.get("text", "")).startswith("ready"),
                                        180)
                    _, first = await deliver_typed(rt, TRUTH, "d1")
                    assert first["state"] == "done" and first["fulfilled"], first
                    goals = server.goals
                    assert len(goals) == 2  # to the room, and home
                    for goal, region in zip(goals, ("room2", "shop"), strict=True):
                        p = goal.pose.pose.position
                        assert (p.x, p.y) == pytest.approx(centre(region))
                        assert goal.pose.header.frame_id == "map"
                    # Feedback showed as the leg's progress, on our key and on ROS 2.
                    driving = [t for t in got.of("task") if isinstance(t, TaskEvent)
                               and t.task_id == "d1" and "m to go" in t.message]
                    assert driving and all(0.3 < t.progress <= 0.4 for t in driving
                                           if t.state == "navigating")
                    ros_events = await asyncio.to_thread(tasks.wait, 3, 10.0)
                    assert {e.message.task_id for e in ros_events} == {"d1"}

                    server.behaviour = "abort"
                    seen, second = await deliver_typed(rt, TRUTH, "d2")
                    assert second["state"] == "failed" and not second["fulfilled"], second
                    assert len(server.goals) == 4  # the room (aborted), then home (tried)
                    why = [str(d.get("text")) for d in rt.lines[seen:]
                           if d.get("event") == "warning"]
                    assert any("room2" in w and "aborted" in w and server.abort_msg in w
                               for w in why), why
                    await rt.close_stdin()
                    assert await rt.wait(60) == 0, rt.stderr.decode()[-2000:]
                finally:
                    server.close()
                    if rt.proc is not None and rt.proc.returncode is None:
                        rt.proc.kill()

    asyncio.run(main())

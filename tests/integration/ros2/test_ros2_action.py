"""bus.ros2.action against the outside peer's NavigateToPose server (not our own adapter)."""

from __future__ import annotations

import asyncio

from bus.config import ZenohConfig
from bus.ros2.action import ActionClient, GoalStatus
from bus.ros2.convert import pose_stamped
from bus.ros2.node import Ros2Node
from bus.zenoh_transport import ZenohTransport
from tests.fixtures.net import free_port
from tests.fixtures.ros2_peer import NavigateToPoseServer, RosPeer

T = 10.0
NAV = "nav2_msgs/action/NavigateToPose"


def _goal(x: float, y: float) -> dict[str, object]:
    return {"pose": pose_stamped(x, y, 0.0, 0.0), "behavior_tree": ""}


def test_goals_succeed_abort_and_cancel_against_an_outside_server() -> None:
    async def scenario() -> None:
        port = free_port()
        async with await ZenohTransport.open(ZenohConfig.loopback(port)) as bus:
            node = await Ros2Node(bus, "krr_test").start()
            client = await ActionClient(node, "/navigate_to_pose", NAV).start()
            with RosPeer(f"tcp/127.0.0.1:{port}") as peer:
                server = NavigateToPoseServer(peer, behaviour="succeed", duration_s=0.3)
                assert await client.wait_for_server(T)
                handle = await client.send_goal(_goal(3.0, 4.0), T)
                assert handle.accepted
                first = await asyncio.wait_for(handle.feedback.get(), T)
                assert 0.0 <= first["distance_remaining"] <= 5.0
                done = await handle.result(T)
                assert done.status is GoalStatus.SUCCEEDED
                got = server.wait_for_goals(1, T)[0]
                assert got.goal_id == handle.goal_id
                assert abs(got.pose.pose.position.x - 3.0) < 1e-9
                assert got.pose.header.frame_id == "map"

                server.behaviour = "abort"
                aborted = await (await client.send_goal(_goal(1.0, 0.0), T)).result(T)
                assert aborted.status is GoalStatus.ABORTED
                assert aborted.result["error_code"] == server.abort_code
                assert aborted.result["error_msg"] == server.abort_msg

                server.behaviour = "never"
                stuck = await client.send_goal(_goal(1.0, 0.0), T)
                try:
                    await stuck.result(0.5, slice_s=0.2)
                    raise AssertionError("a goal that never ends ended")
                except TimeoutError:
                    pass
                assert await stuck.cancel(T)
                assert (await stuck.result(T)).status is GoalStatus.CANCELED
                server.close()
                await asyncio.wait_for(client.down.wait(), T)
            await client.close()
            await node.close()

    asyncio.run(scenario())


def test_the_client_speaks_with_the_hashes_the_server_announces() -> None:
    """A Nav2 built from another definition announces other hashes: they are the ones used."""
    other = "RIHS01_" + "ab" * 32

    async def scenario() -> None:
        port = free_port()
        async with await ZenohTransport.open(ZenohConfig.loopback(port)) as bus:
            node = await Ros2Node(bus, "krr_test").start()
            client = await ActionClient(node, "/other_nav", NAV).start()
            with RosPeer(f"tcp/127.0.0.1:{port}") as peer:
                for part, srv in (("send_goal", f"{NAV}_SendGoal"),
                                  ("get_result", f"{NAV}_GetResult")):
                    peer.declare_entity("SS", f"/other_nav/_action/{part}", srv,
                                        type_hash=other)
                assert await client.wait_for_server(T, settle_s=0.5)
                assert client.get_result.key.endswith("/" + other)
                # No token for cancel_goal: our computed hash.
                assert client.cancel_goal.key.endswith(
                    "/" + node.types.type_hash("action_msgs/srv/CancelGoal"))
            await asyncio.wait_for(client.down.wait(), T)
            await client.close()
            await node.close()

    asyncio.run(scenario())

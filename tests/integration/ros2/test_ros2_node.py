"""bus.ros2.node on real zenoh sessions on loopback: topics, latching, services, bad samples."""

from __future__ import annotations

import asyncio

from bus.config import ZenohConfig
from bus.ros2.node import Ros2Node
from bus.ros2.wire import LATCHED_QOS, Attachment
from bus.zenoh_transport import ZenohTransport
from tests.fixtures.net import free_port

T = 5.0


def test_node_pub_sub_latched_service_and_bad_samples() -> None:
    async def scenario() -> None:
        cfg = ZenohConfig.loopback(free_port())
        async with await ZenohTransport.open(cfg) as a, await ZenohTransport.open(cfg) as b:
            logs: list[str] = []
            robot = await Ros2Node(a, "robot").start()
            peer = await Ros2Node(b, "peer", log=logs.append).start()
            cmd = await robot.publisher("/cmd_vel", "geometry_msgs/msg/Twist")
            grid = await robot.publisher("/map", "nav_msgs/msg/OccupancyGrid", LATCHED_QOS)
            grid.publish({"header": {"frame_id": "map"}, "info": {"width": 2, "height": 1},
                          "data": [0, 100]})
            sub = await peer.subscription("/cmd_vel", "geometry_msgs/msg/Twist")
            assert await a.wait_for_subscribers(cmd.key, T)
            cmd.publish({"linear": {"x": 0.3}})
            got = await sub.recv(T)
            assert got.message["linear"]["x"] == 0.3
            assert got.attachment is not None and got.attachment.sequence == 1
            assert got.attachment.gid == cmd.gid

            late = await peer.subscription("/map", "nav_msgs/msg/OccupancyGrid", LATCHED_QOS)
            assert (await late.recv(T)).message["data"].tolist() == [0, 100]

            server = await robot.server("/cancel", "action_msgs/srv/CancelGoal")
            client = await peer.client("/cancel", "action_msgs/srv/CancelGoal")

            async def serve() -> None:
                req = await server.take(T)
                server.respond(req, {"return_code": 2})

            serving = asyncio.create_task(serve())
            assert (await client.call({}, T))["return_code"] == 2
            await serving

            # Bad samples on /cmd_vel: each is dropped with one line; the stream goes on.
            raw = a.declare_wire_publisher(cmd.key)
            good = robot.types.encode("geometry_msgs/msg/Twist", {"linear": {"x": 0.1}})
            raw.put(b"\x00\x01\x00\x00zz", Attachment(9, 1, bytes(16)).encode())
            raw.put(good, None)
            wrong = await robot.publisher("/cmd_vel", "geometry_msgs/msg/PoseStamped")
            wrong.publish({})
            cmd.publish({"linear": {"x": 0.2}})
            assert (await sub.recv(T)).message["linear"]["x"] == 0.2
            assert sub.dropped_bad == 3
            assert any("bad CDR" in line for line in logs)
            assert any("no attachment" in line for line in logs)
            assert any("type geometry_msgs/msg/PoseStamped" in line for line in logs)

            tokens = {t.key for t in a.tokens}
            assert robot.token_key in tokens and cmd.token_key in tokens
            assert server.token_key in tokens
            await robot.close()
            await peer.close()
            assert not a.tokens

    asyncio.run(asyncio.wait_for(scenario(), 60))

"""The outside ROS 2 peer fixture checks itself: hashes, keys, attachments, tokens, actions.

The last test is the independent cross-check: zenoh-ros2-sdk, another implementation of
rmw_zenoh's wire format, receives a Twist the fixture publishes.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator

import numpy as np
import pytest

from tests.fixtures.ros2_peer import (
    ATTACHMENT_SIZE,
    DEFAULT_QOS,
    TRANSIENT_LOCAL_QOS,
    GoalStatus,
    NavigateToPoseServer,
    RosPeer,
    RosTypes,
    goal_uuid,
    parse_attachment,
    zenoh_router,
)

T = 5.0  # seconds: generous for loopback

TWIST_HASH = "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a"
KNOWN = {
    "example_interfaces/srv/AddTwoInts":
        "RIHS01_e118de6bf5eeb66a2491b5bda11202e7b68f198d6f67922cf30364858239c81a",
    "example_interfaces/action/Fibonacci_SendGoal":
        "RIHS01_d1a57fb2a4afe8c21e34fb10db206f16ce6729b28531141472df92277c55b557",
    "action_msgs/srv/CancelGoal":
        "RIHS01_573d8b0a534451d7bc2ac8c5ffde8ac14b8593b7001175d0cd6516dcbeb8689a",
    "geometry_msgs/msg/Twist": TWIST_HASH,
    "sensor_msgs/msg/LaserScan":
        "RIHS01_64c191398013af96509d518dac71d5164f9382553fce5c1f8cca5be7924bd828",
    "nav_msgs/msg/Odometry":
        "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0",
    "geometry_msgs/msg/PoseStamped":
        "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8",
}
NAV = "nav2_msgs/action/NavigateToPose"


@pytest.fixture
def router() -> Iterator[str]:
    with zenoh_router() as endpoint:
        yield endpoint


@pytest.fixture
def types() -> RosTypes:
    return RosTypes()


def twist(types: RosTypes, vx: float, wz: float) -> object:
    v3 = "geometry_msgs/msg/Vector3"
    return types.make("geometry_msgs/msg/Twist", linear=types.make(v3, x=vx),
                      angular=types.make(v3, z=wz))


def pose_stamped(types: RosTypes, x: float, y: float) -> object:
    header = types.make("std_msgs/msg/Header", frame_id="map")
    position = types.make("geometry_msgs/msg/Point", x=x, y=y)
    orientation = types.make("geometry_msgs/msg/Quaternion", w=1.0)
    pose = types.make("geometry_msgs/msg/Pose", position=position, orientation=orientation)
    return types.make("geometry_msgs/msg/PoseStamped", header=header, pose=pose)


# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", sorted(KNOWN))
def test_known_answer_hashes(types: RosTypes, name: str) -> None:
    assert types.hash_of(name) == KNOWN[name]


def test_own_walk_agrees_with_rosbags_on_messages(types: RosTypes) -> None:
    for name in ("geometry_msgs/msg/Twist", "nav_msgs/msg/OccupancyGrid",
                 "action_msgs/msg/GoalStatusArray", "sensor_msgs/msg/LaserScan",
                 "tf2_msgs/msg/TFMessage"):
        assert types.hash_of(name) == types.store.hash_rihs01(name), name


def test_service_description_shape(types: RosTypes) -> None:
    desc = types.type_description("example_interfaces/srv/AddTwoInts")
    top = desc["type_description"]
    assert top["type_name"] == "example_interfaces/srv/AddTwoInts"
    assert [f["name"] for f in top["fields"]] == [
        "request_message", "response_message", "event_message"]
    names = [d["type_name"] for d in desc["referenced_type_descriptions"]]
    assert names == sorted(names)
    assert "example_interfaces/srv/AddTwoInts_Event" in names
    assert "service_msgs/msg/ServiceEventInfo" in names
    event = next(d for d in desc["referenced_type_descriptions"]
                 if d["type_name"].endswith("_Event"))
    request = next(f for f in event["fields"] if f["name"] == "request")
    assert request["type"] == {"type_id": 97, "capacity": 1, "string_capacity": 0,
                               "nested_type_name": "example_interfaces/srv/AddTwoInts_Request"}


def test_cdr_round_trip_and_header(types: RosTypes) -> None:
    data = types.serialize(twist(types, 0.2, -0.1), "geometry_msgs/msg/Twist")
    assert data[:4] == b"\x00\x01\x00\x00"
    assert len(data) == 52
    back = types.deserialize(data, "geometry_msgs/msg/Twist")
    assert (back.linear.x, back.angular.z) == (0.2, -0.1)


def test_twist_on_cmd_vel_with_attachment_and_tokens(router: str) -> None:
    with RosPeer(router, node="talker") as a, RosPeer(router, node="listener") as b:
        sub = b.subscribe("/cmd_vel", "geometry_msgs/msg/Twist")
        pub = a.publisher("/cmd_vel", "geometry_msgs/msg/Twist")
        assert pub.key == f"0/cmd_vel/geometry_msgs::msg::dds_::Twist_/{TWIST_HASH}"
        assert sub.key_expr == "0/cmd_vel/geometry_msgs::msg::dds_::Twist_/*"
        assert b.zid in pub.wait_for_subscriber(T)

        before = time.time_ns()
        sent = pub.publish(twist(a.types, 0.25, 0.5))
        pub.publish(twist(a.types, 0.0, 0.0))
        first, second = sub.wait(2, T)[:2]

        assert first.key == pub.key and first.hash == TWIST_HASH
        assert first.attachment == sent and len(first.attachment) == ATTACHMENT_SIZE
        att = parse_attachment(first.attachment)
        assert att.sequence == 1 and att.gid == pub.gid
        assert before <= att.timestamp_ns <= time.time_ns()
        assert parse_attachment(second.attachment).sequence == 2
        assert first.payload[:4] == b"\x00\x01\x00\x00" and first.error is None
        assert (first.message.linear.x, first.message.angular.z) == (0.25, 0.5)

        tokens = a.tokens()
        for peer, node in ((a, "talker"), (b, "listener")):
            assert f"@ros2_lv/0/{peer.zid}/0/0/NN/%/%/{node}" in tokens
        mp = f"%cmd_vel/geometry_msgs::msg::dds_::Twist_/{TWIST_HASH}/{DEFAULT_QOS}"
        assert pub.token_key in tokens and pub.token_key.endswith("/MP/%/%/talker/" + mp)
        assert sub.token_key in tokens and sub.token_key.endswith("/MS/%/%/listener/" + mp)

        sub.close()
        deadline = time.monotonic() + T
        while sub.token_key in a.tokens() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert sub.token_key not in a.tokens()


def test_transient_local_map_reaches_a_late_subscriber(router: str) -> None:
    with RosPeer(router, node="map_server") as a:
        types = a.types
        info = types.make("nav_msgs/msg/MapMetaData", resolution=0.05, width=4, height=2)
        grid = types.make("nav_msgs/msg/OccupancyGrid",
                          header=types.make("std_msgs/msg/Header", frame_id="map"), info=info,
                          data=np.array([0, 100, -1, 0, 0, 0, 100, 0], dtype=np.int8))
        pub = a.publisher("/map", "nav_msgs/msg/OccupancyGrid", transient_local=True)
        assert pub.token_key.endswith("/" + TRANSIENT_LOCAL_QOS)
        sent = pub.publish(grid)
        time.sleep(0.2)  # the sample is published before anyone listens
        with RosPeer(router, node="late") as b:
            sub = b.subscribe("/map", "nav_msgs/msg/OccupancyGrid", transient_local=True)
            got = sub.wait(1, T)[0]
            assert got.key == pub.key and got.attachment == sent
            assert got.message.info.width == 4 and got.message.header.frame_id == "map"
            assert list(got.message.data) == [0, 100, -1, 0, 0, 0, 100, 0]
            assert sub.token_key.endswith("/" + TRANSIENT_LOCAL_QOS)


def test_service_call_echoes_sequence_and_gid(router: str) -> None:
    srv = "example_interfaces/srv/AddTwoInts"
    with RosPeer(router, node="adder") as a, RosPeer(router, node="caller") as b:
        server = a.serve("/add_two_ints", srv, lambda r: r.reply(
            a.make(f"{srv}_Response", sum=r.message.a + r.message.b)))
        dds = "example_interfaces::srv::dds_::AddTwoInts_"
        assert server.key == f"0/add_two_ints/{dds}/{KNOWN[srv]}"
        b.wait_for_entity("SS", "/add_two_ints", timeout=T)
        for n in (1, 2):
            reply = b.call(server.key, f"{srv}_Request", b.make(f"{srv}_Request", a=n, b=40), T)
            assert reply.message.sum == 40 + n
            request = server.requests.items()[-1]
            asked, echoed = parse_attachment(request.attachment), parse_attachment(reply.attachment)
            assert (echoed.sequence, echoed.gid) == (asked.sequence, asked.gid) == (n, asked.gid)
        assert any("/SC/%/%/caller/%add_two_ints/" in k for k in a.tokens())


def send_goal(client: RosPeer, server: NavigateToPoseServer, x: float, y: float) -> bytes:
    uuid = goal_uuid(client.types)
    request = client.make(f"{NAV}_SendGoal_Request", goal_id=uuid,
                          goal=client.make(f"{NAV}_Goal", pose=pose_stamped(client.types, x, y),
                                           behavior_tree=""))
    reply = client.call(server.keys.send_goal, f"{NAV}_SendGoal_Request", request, T)
    assert reply.message.accepted
    return bytes(uuid.uuid.tobytes())


def get_result(client: RosPeer, server: NavigateToPoseServer, goal_id: bytes) -> object:
    request = client.make(f"{NAV}_GetResult_Request", goal_id=goal_uuid(client.types, goal_id))
    return client.call(server.keys.get_result, f"{NAV}_GetResult_Request", request, T).message


def test_navigate_to_pose_success_abort_and_cancel(router: str) -> None:
    with RosPeer(router, node="bt_navigator") as nav, RosPeer(router, node="commander") as cmd:
        ok = NavigateToPoseServer(nav, "navigate_to_pose", "succeed", duration_s=0.3)
        bad = NavigateToPoseServer(nav, "navigate_abort", "abort", duration_s=0.2)
        stuck = NavigateToPoseServer(nav, "navigate_stuck", "never", duration_s=0.2)
        try:
            tokens_kinds = [k.split("/")[5] for k in ok.token_keys]
            assert tokens_kinds == ["SS", "SS", "SS", "MP", "MP"]
            assert ok.keys.send_goal.startswith(
                "0/navigate_to_pose/_action/send_goal/nav2_msgs::action::dds_::"
                "NavigateToPose_SendGoal_/RIHS01_")
            assert ok.keys.cancel_goal.endswith(KNOWN["action_msgs/srv/CancelGoal"])
            assert "%navigate_to_pose%_action%status" in ok.token_keys[4]
            assert ok.token_keys[4].endswith(TRANSIENT_LOCAL_QOS)
            for name in ("/navigate_to_pose", "/navigate_abort", "/navigate_stuck"):
                cmd.wait_for_entity("SS", f"{name}/_action/get_result", timeout=T)

            feedback = cmd.subscribe("/navigate_to_pose/_action/feedback",
                                     f"{NAV}_FeedbackMessage")
            status = cmd.subscribe("/navigate_to_pose/_action/status",
                                   "action_msgs/msg/GoalStatusArray", transient_local=True)
            nav.wait_for_entity("MS", "/navigate_to_pose/_action/feedback", timeout=T)

            # get_result right after send_goal: the reply waits for the goal's end.
            gid = send_goal(cmd, ok, 3.0, 4.0)
            started = time.monotonic()
            result = get_result(cmd, ok, gid)
            assert time.monotonic() - started > 0.15
            assert result.status == GoalStatus.SUCCEEDED and result.result.error_code == 0
            goal = ok.wait_for_goals(1, T)[0]
            assert goal.goal_id == gid and goal.pose.pose.position.x == 3.0
            assert goal.pose.header.frame_id == "map"
            distances = [s.message.feedback.distance_remaining for s in feedback.received
                         if s.message is not None]
            assert len(distances) >= 3 and distances[0] > distances[-1]
            assert distances == sorted(distances, reverse=True)
            assert all(bytes(s.message.goal_id.uuid.tobytes()) == gid for s in feedback.received)
            seen = {st.status for s in status.received for st in s.message.status_list}
            assert {GoalStatus.EXECUTING, GoalStatus.SUCCEEDED} <= seen

            gid = send_goal(cmd, bad, 1.0, 0.0)
            result = get_result(cmd, bad, gid)
            assert result.status == GoalStatus.ABORTED and result.result.error_code == 9000

            gid = send_goal(cmd, stuck, 1.0, 1.0)
            answer: list[object] = []
            waiter = threading.Thread(target=lambda: answer.append(get_result(cmd, stuck, gid)))
            waiter.start()
            time.sleep(0.3)
            assert not answer  # "never" holds the result
            info = cmd.make("action_msgs/msg/GoalInfo", goal_id=goal_uuid(cmd.types, gid))
            cancel = cmd.call(stuck.keys.cancel_goal, "action_msgs/srv/CancelGoal_Request",
                              cmd.make("action_msgs/srv/CancelGoal_Request", goal_info=info), T)
            assert cancel.message.return_code == 0
            canceling = cancel.message.goals_canceling
            assert [bytes(g.goal_id.uuid.tobytes()) for g in canceling] == [gid]
            waiter.join(T)
            assert answer and answer[0].status == GoalStatus.CANCELED
        finally:
            for server in (ok, bad, stuck):
                server.close()


def test_zenoh_ros2_sdk_receives_our_twist(router: str) -> None:
    import zenoh_ros2_sdk
    from zenoh_ros2_sdk.session import ZenohSession

    host, port = router.removeprefix("tcp/").rsplit(":", 1)
    types = RosTypes()
    got: list[object] = []
    arrived = threading.Event()

    def on_msg(msg: object) -> None:
        got.append(msg)
        arrived.set()

    ZenohSession._instance = None  # the SDK keeps one session per process
    sdk_sub = zenoh_ros2_sdk.ROS2Subscriber(
        topic="/cmd_vel", msg_type="geometry_msgs/msg/Twist", callback=on_msg,
        msg_definition=types.msgdef("geometry_msgs/msg/Twist"), type_hash=TWIST_HASH,
        node_name="sdk_listener", router_ip=host, router_port=int(port),
    )
    try:
        with RosPeer(router, node="talker") as peer:
            pub = peer.publisher("/cmd_vel", "geometry_msgs/msg/Twist")
            token = pub.wait_for_subscriber(T)
            assert "/MS/%/%/sdk_listener/%cmd_vel/geometry_msgs::msg::dds_::Twist_/" in token
            assert TWIST_HASH in token
            deadline = time.monotonic() + T
            while not arrived.is_set() and time.monotonic() < deadline:
                pub.publish(twist(peer.types, 0.3, -0.2))
                arrived.wait(0.2)
            assert got, "zenoh-ros2-sdk received nothing"
            msg = got[0]
            assert (msg.linear.x, msg.angular.z) == (0.3, -0.2)  # type: ignore[attr-defined]
    finally:
        sdk_sub.close()
        if ZenohSession._instance is not None:
            ZenohSession._instance.close()
        ZenohSession._instance = None

"""rmw_zenoh's names and framing (bus.ros2.wire): known answers from rmw_zenoh's design."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from bus.errors import BadInputError
from bus.ros2.wire import (
    ATTACHMENT_SIZE,
    DEFAULT_QOS,
    LATCHED_QOS,
    SENSOR_QOS,
    Attachment,
    DataKey,
    EntityKind,
    KeyStyle,
    Qos,
    data_key,
    dds_type,
    entity_token,
    node_token,
    parse_data_key,
    parse_entity_token,
    ros_type_of,
)

TWIST_HASH = "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a"


def test_topic_key_is_rmw_zenohs() -> None:
    assert data_key(0, "/cmd_vel", "geometry_msgs/msg/Twist", TWIST_HASH) == (
        f"0/cmd_vel/geometry_msgs::msg::dds_::Twist_/{TWIST_HASH}")
    assert data_key(7, "/robot/scan", "sensor_msgs/msg/LaserScan", "RIHS01_x").startswith(
        "7/robot/scan/sensor_msgs::msg::dds_::LaserScan_/")


def test_bridge_keys_are_the_bare_topic() -> None:
    assert data_key(0, "/cmd_vel", "geometry_msgs/msg/Twist", TWIST_HASH,
                    KeyStyle.BRIDGE) == "cmd_vel"


def test_dds_type_names_round_trip() -> None:
    assert dds_type("nav2_msgs/action/NavigateToPose_SendGoal") == (
        "nav2_msgs::action::dds_::NavigateToPose_SendGoal_")
    assert ros_type_of("geometry_msgs::msg::dds_::Twist_") == "geometry_msgs/msg/Twist"
    with pytest.raises(BadInputError, match="bad ROS 2 type"):
        dds_type("Twist")


def test_tokens_follow_the_graph_format() -> None:
    assert node_token(0, "abc", 3, "", "krr_sim") == "@ros2_lv/0/abc/3/3/NN/%/%/krr_sim"
    token = entity_token(0, "abc", 3, 4, EntityKind.PUBLISHER, "", "krr_sim", "/cmd_vel",
                         "geometry_msgs/msg/Twist", TWIST_HASH, DEFAULT_QOS)
    assert token == ("@ros2_lv/0/abc/3/4/MP/%/%/krr_sim/%cmd_vel/"
                     f"geometry_msgs::msg::dds_::Twist_/{TWIST_HASH}/::,10:,:,:,,")


def test_qos_strings() -> None:
    assert DEFAULT_QOS.encode() == "::,10:,:,:,,"
    assert LATCHED_QOS.encode() == ":1:,1:,:,:,,"  # what a map server announces


def test_qos_strings_parse_back() -> None:
    for qos in (DEFAULT_QOS, LATCHED_QOS, SENSOR_QOS):
        assert Qos.decode(qos.encode()) == qos
    assert Qos.decode("1:2:1,7:,:,:,,") == Qos(depth=7)  # every default spelled out
    with pytest.raises(BadInputError, match="bad ROS 2 QoS"):
        Qos.decode("x:y")


def test_data_keys_parse_back() -> None:
    key = data_key(4, "/robot/scan", "sensor_msgs/msg/LaserScan", "RIHS01_ab")
    assert parse_data_key(key) == DataKey(4, "/robot/scan", "sensor_msgs/msg/LaserScan",
                                          "RIHS01_ab")
    twist = "geometry_msgs::msg::dds_::Twist_"
    for other in ("krr/robot1/pose", "cmd_vel", f"0/{twist}/RIHS01_a",
                  "0/cmd_vel/Twist/RIHS01_a", f"999/cmd_vel/{twist}/RIHS01_a"):
        assert parse_data_key(other) is None


def test_entity_tokens_parse_back() -> None:
    token = entity_token(2, "abc", 3, 4, EntityKind.PUBLISHER, "/krr", "krr_sim", "/map",
                         "nav_msgs/msg/OccupancyGrid", "RIHS01_ab", LATCHED_QOS)
    parsed = parse_entity_token(token)
    assert parsed is not None
    assert (parsed.domain, parsed.kind, parsed.topic, parsed.ros_type, parsed.qos) == (
        2, EntityKind.PUBLISHER, "/map", "nav_msgs/msg/OccupancyGrid", LATCHED_QOS)
    assert parse_entity_token(node_token(0, "abc", 3, "", "krr_sim")) is None


@given(st.integers(1, 2**62), st.integers(0, 2**62), st.binary(min_size=16, max_size=16))
def test_attachment_round_trips_in_33_bytes(seq: int, stamp: int, gid: bytes) -> None:
    wire = Attachment(seq, stamp, gid).encode()
    assert len(wire) == ATTACHMENT_SIZE and wire[16] == 16
    assert Attachment.decode(wire) == Attachment(seq, stamp, gid)


def test_bad_attachments_are_named() -> None:
    with pytest.raises(BadInputError, match="no attachment"):
        Attachment.decode(None)
    with pytest.raises(BadInputError, match="12 bytes, not 33"):
        Attachment.decode(b"x" * 12)


@pytest.mark.parametrize("name", ["", "/", "/9lives", "/a b", "/a//b"])
def test_bad_names_are_refused(name: str) -> None:
    with pytest.raises(BadInputError, match="bad ROS 2 topic"):
        data_key(0, name, "geometry_msgs/msg/Twist", TWIST_HASH)

"""CDR and RIHS01 hashes (bus.ros2.cdr): official hashes as known answers, bad bytes as data."""

from __future__ import annotations

import numpy as np
import pytest

from bus.ros2.cdr import CDR_HEADER, CdrError, interfaces

# Official hashes: ROS 2's documentation and rmw_zenoh's design (Twist, AddTwoInts), rmw_zenoh
# peers' tests (CancelGoal, Fibonacci's send_goal), ../shared/notes/ros2-over-zenoh.md.
KNOWN = {
    "geometry_msgs/msg/Twist":
        "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a",
    "sensor_msgs/msg/LaserScan":
        "RIHS01_64c191398013af96509d518dac71d5164f9382553fce5c1f8cca5be7924bd828",
    "nav_msgs/msg/Odometry":
        "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0",
    "geometry_msgs/msg/PoseStamped":
        "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8",
    "action_msgs/srv/CancelGoal":
        "RIHS01_573d8b0a534451d7bc2ac8c5ffde8ac14b8593b7001175d0cd6516dcbeb8689a",
}


@pytest.mark.parametrize(("ros_type", "expected"), sorted(KNOWN.items()))
def test_official_hashes(ros_type: str, expected: str) -> None:
    assert interfaces().type_hash(ros_type) == expected


def test_service_and_action_hashes_match_ros2s(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from bus.ros2.cdr import Interfaces

    (tmp_path / "example_interfaces" / "srv").mkdir(parents=True)
    (tmp_path / "example_interfaces" / "srv" / "AddTwoInts.srv").write_text(
        "int64 a\nint64 b\n---\nint64 sum\n")
    (tmp_path / "example_interfaces" / "action").mkdir()
    (tmp_path / "example_interfaces" / "action" / "Fibonacci.action").write_text(
        "int32 order\n---\nint32[] sequence\n---\nint32[] sequence\n")
    types = Interfaces(extra_dirs=(tmp_path,))
    assert types.type_hash("example_interfaces/srv/AddTwoInts") == (
        "RIHS01_e118de6bf5eeb66a2491b5bda11202e7b68f198d6f67922cf30364858239c81a")
    assert types.type_hash("example_interfaces/action/Fibonacci_SendGoal") == (
        "RIHS01_d1a57fb2a4afe8c21e34fb10db206f16ce6729b28531141472df92277c55b557")


def test_twist_is_52_bytes_of_little_endian_cdr() -> None:
    cdr = interfaces().encode("geometry_msgs/msg/Twist", {"linear": {"x": 0.5}})
    assert len(cdr) == 52 and cdr[:4] == CDR_HEADER
    assert interfaces().decode("geometry_msgs/msg/Twist", cdr)["linear"]["x"] == 0.5


def test_messages_round_trip_as_dicts() -> None:
    msg = {"header": {"frame_id": "laser", "stamp": {"sec": 3, "nanosec": 5}},
           "angle_min": -1.5, "ranges": np.array([1.0, 2.5], dtype=np.float32)}
    back = interfaces().decode("sensor_msgs/msg/LaserScan",
                               interfaces().encode("sensor_msgs/msg/LaserScan", msg))
    assert back["header"] == msg["header"] and back["angle_min"] == -1.5
    assert back["ranges"].tolist() == [1.0, 2.5]


def test_our_interfaces_are_known() -> None:
    for name in ("Belief", "DialogTurn", "TaskEvent"):
        assert interfaces().type_hash(f"krr_assistant_msgs/msg/{name}").startswith("RIHS01_")
    assert "MSG: krr_assistant_msgs/SlotValue" in interfaces().msgdef(
        "krr_assistant_msgs/msg/Belief")
    assert interfaces().knows("nav2_msgs/action/NavigateToPose_SendGoal_Request")


@pytest.mark.parametrize("payload", [b"", b"\x00\x01\x00\x00", b"\x01\x00\x00\x00" + bytes(48),
                                     b"\x00\x01\x00\x00" + bytes(7)])
def test_bad_cdr_is_one_clear_error(payload: bytes) -> None:
    with pytest.raises(CdrError, match="geometry_msgs/msg/Twist"):
        interfaces().decode("geometry_msgs/msg/Twist", payload)


def test_unknown_fields_and_types_are_named() -> None:
    with pytest.raises(CdrError, match="no field 'speed'"):
        interfaces().encode("geometry_msgs/msg/Twist", {"speed": 1})
    with pytest.raises(CdrError, match="unknown ROS 2 type"):
        interfaces().type_hash("geometry_msgs/msg/Nope")

"""`run --ros2` and `--nav nav2` settings, and reading the ROS graph's entity tokens."""

from __future__ import annotations

import pytest

from assistant.cli import build_parser, command_modules
from assistant.runtime.settings import NavKind, RunSettings
from bus.errors import BadInputError
from bus.ros2.wire import EntityKind, parse_entity_token

PARSER = build_parser(command_modules())


def _settings(*argv: str) -> RunSettings:
    return RunSettings.from_args(PARSER.parse_args(["run", *argv]))


def test_ros2_spawns_no_simulator_and_keeps_remapped_names() -> None:
    s = _settings("--ros2", "--ros2-odom", "robot/odom", "--ros2-state-prefix", "/me",
                  "--ros-domain", "7")
    assert s.ros2.enabled and s.ros2.domain == 7 and not s.spawn_sim
    assert s.topics.odom == "/robot/odom" and s.topics.scan == "/scan"
    assert (s.topics.belief, s.topics.dialog, s.topics.task) == ("/me/belief", "/me/dialog",
                                                                 "/me/task")
    assert s.nav is NavKind.OWN and s.command_delay is None
    off = _settings()
    assert not off.ros2.enabled and off.spawn_sim


def test_nav2_implies_ros2() -> None:
    s = _settings("--nav", "nav2", "--nav2-action", "/robot/navigate_to_pose")
    assert s.ros2.enabled and s.nav is NavKind.NAV2
    assert s.topics.nav2_action == "/robot/navigate_to_pose"


@pytest.mark.parametrize(("argv", "says"), [
    (["--ros2", "--sim", "grid"], "cannot go with --sim grid"),
    (["--ros2", "--ros2-scan", "2scan"], "--ros2-scan"),
    (["--leg-timeout", "0"], "--leg-timeout"),
    (["--ros2", "--ros2-command-delay", "-1"], "--ros2-command-delay"),
])
def test_bad_ros2_settings_raise_one_line(argv: list[str], says: str) -> None:
    with pytest.raises(BadInputError, match=says):
        _settings(*argv)


def test_entity_tokens_are_read_and_others_skipped() -> None:
    key = ("@ros2_lv/0/6919ab/1/4/SS/%/%robot/nav/%navigate_to_pose%_action%send_goal/"
           "nav2_msgs::action::dds_::NavigateToPose_SendGoal_/RIHS01_ab/::,10:,:,:,,")
    tok = parse_entity_token(key)
    assert tok is not None
    assert tok.kind is EntityKind.SERVICE and tok.namespace == "/robot"
    assert tok.topic == "/navigate_to_pose/_action/send_goal" and tok.type_hash == "RIHS01_ab"
    assert parse_entity_token("@ros2_lv/0/6919ab/1/1/NN/%/%/robot") is None
    assert parse_entity_token("krr/robot1/alive/sim") is None
    assert parse_entity_token(key.replace("/SS/", "/XX/")) is None

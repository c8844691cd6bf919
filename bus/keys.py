"""The key expressions of DESIGN.md's bus contract, per robot, and the message type of each key.

Every key is ``krr/<robot>/<suffix>``; ``Keys("robot1").pose == "krr/robot1/pose"``. Two keys go
beyond the DESIGN.md table, with its conventions (one producer each): ``nav/move`` (nav: one
`MoveResult` per executed grid move, what R-Max learns from) and ``request/error`` (the runtime
that validates ``request``: one `ErrorReply` per bad request).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from bus.errors import ConfigError
from bus.messages import (
    Belief,
    Clock,
    CmdVel,
    DeliveryRequest,
    DialogTurn,
    ErrorReply,
    KnowledgeUpdate,
    MoveResult,
    NavGoal,
    NavResult,
    Odom,
    Pose,
    Scan,
    TaskEvent,
    Truth,
    Walkers,
)

ROOT = "krr"
"""First chunk of every key."""

DEFAULT_ROBOT = "robot1"
"""The robot id when none is given."""

_CHUNK = re.compile(r"^[A-Za-z0-9_\-]+$")

#: Key suffix -> the message type published on it (one producer per key).
SUFFIX_TYPES: dict[str, type] = {
    "sim/clock": Clock,
    "sim/scan": Scan,
    "sim/odom": Odom,
    "sim/truth": Truth,
    "sim/walkers": Walkers,
    "cmd_vel": CmdVel,
    "pose": Pose,
    "nav/goal": NavGoal,
    "nav/result": NavResult,
    "nav/move": MoveResult,
    "belief": Belief,
    "dialog": DialogTurn,
    "task": TaskEvent,
    "knowledge": KnowledgeUpdate,
    "request": DeliveryRequest,
    "request/error": ErrorReply,
}


def _check_chunk(what: str, value: str) -> str:
    if not _CHUNK.match(value):
        raise ConfigError(
            f"bad {what} {value!r}: use letters, digits, '_' or '-' (no '/', '*', '$', '?', '#')"
        )
    return value


@dataclass(frozen=True, slots=True)
class Keys:
    """All key expressions of one robot.

    Attributes are the concrete keys (``clock``, ``scan``, ``odom``, ``truth``, ``walkers``,
    ``cmd_vel``, ``pose``, ``nav_goal``, ``nav_result``, ``nav_move``, ``belief``, ``dialog``,
    ``task``, ``knowledge``, ``request``, ``request_error``); ``alive(component)`` names a
    liveliness token and ``everything`` / ``alive_all`` are wildcard expressions for subscribers.
    """

    robot: str = DEFAULT_ROBOT
    """Robot id, one key chunk (letters, digits, '_' or '-')."""

    def __post_init__(self) -> None:
        _check_chunk("robot id", self.robot)

    @property
    def prefix(self) -> str:
        """``krr/<robot>``, without a trailing slash."""
        return f"{ROOT}/{self.robot}"

    def key(self, suffix: str) -> str:
        """``krr/<robot>/<suffix>``."""
        return f"{self.prefix}/{suffix}"

    @property
    def clock(self) -> str:
        """Sim time (`Clock`)."""
        return self.key("sim/clock")

    @property
    def scan(self) -> str:
        """Lidar sweeps (`Scan`)."""
        return self.key("sim/scan")

    @property
    def odom(self) -> str:
        """Wheel odometry increments (`Odom`)."""
        return self.key("sim/odom")

    @property
    def truth(self) -> str:
        """Ground-truth pose, evaluation only (`Truth`)."""
        return self.key("sim/truth")

    @property
    def walkers(self) -> str:
        """Walkers and blocked areas (`Walkers`)."""
        return self.key("sim/walkers")

    @property
    def cmd_vel(self) -> str:
        """Drive commands (`CmdVel`)."""
        return self.key("cmd_vel")

    @property
    def pose(self) -> str:
        """EKF pose (`Pose`)."""
        return self.key("pose")

    @property
    def nav_goal(self) -> str:
        """Navigation tasks (`NavGoal`)."""
        return self.key("nav/goal")

    @property
    def nav_result(self) -> str:
        """Navigation task outcomes (`NavResult`)."""
        return self.key("nav/result")

    @property
    def nav_move(self) -> str:
        """Executed grid moves (`MoveResult`)."""
        return self.key("nav/move")

    @property
    def belief(self) -> str:
        """Dialog belief after each turn (`Belief`)."""
        return self.key("belief")

    @property
    def dialog(self) -> str:
        """One event per dialog turn (`DialogTurn`)."""
        return self.key("dialog")

    @property
    def task(self) -> str:
        """Delivery lifecycle (`TaskEvent`)."""
        return self.key("task")

    @property
    def knowledge(self) -> str:
        """Knowledge-base updates (`KnowledgeUpdate`)."""
        return self.key("knowledge")

    @property
    def request(self) -> str:
        """Text delivery requests from anyone (`DeliveryRequest`)."""
        return self.key("request")

    @property
    def request_error(self) -> str:
        """Replies to bad requests (`ErrorReply`)."""
        return self.key("request/error")

    def alive(self, component: str) -> str:
        """Liveliness token key of one component, e.g. ``krr/robot1/alive/sim``."""
        return self.key(f"alive/{_check_chunk('component name', component)}")

    @property
    def alive_all(self) -> str:
        """Every liveliness token of this robot (``krr/<robot>/alive/*``)."""
        return self.key("alive/*")

    @property
    def everything(self) -> str:
        """Every key of this robot (``krr/<robot>/**``)."""
        return self.key("**")

    def message_type(self, key: str) -> type | None:
        """The message type published on a concrete key of this robot, None if not a known key."""
        head = self.prefix + "/"
        if not key.startswith(head):
            return None
        return SUFFIX_TYPES.get(key[len(head) :])


def robot_of(key: str) -> str | None:
    """The robot id of a ``krr/<robot>/...`` key, None for other keys."""
    parts = key.split("/")
    if len(parts) >= 3 and parts[0] == ROOT:
        return parts[1]
    return None


def message_type_of(key: str) -> type | None:
    """The message type of any robot's concrete key, None when the key is not in the table."""
    robot = robot_of(key)
    if robot is None or not _CHUNK.match(robot):
        return None
    return SUFFIX_TYPES.get(key[len(ROOT) + len(robot) + 2 :])


ALL_ROBOTS = f"{ROOT}/**"
"""Every key of every robot."""

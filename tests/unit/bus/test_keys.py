import pytest

from bus.errors import BadInputError, ConfigError
from bus.keyexpr import check_expr, check_key, matches
from bus.keys import SUFFIX_TYPES, Keys, message_type_of, robot_of
from bus.messages import MESSAGE_TYPES, DeliveryRequest, Pose


def test_design_table_keys() -> None:
    k = Keys()
    assert k.pose == "krr/robot1/pose"
    assert k.clock == "krr/robot1/sim/clock"
    assert k.scan == "krr/robot1/sim/scan"
    assert k.odom == "krr/robot1/sim/odom"
    assert k.truth == "krr/robot1/sim/truth"
    assert k.walkers == "krr/robot1/sim/walkers"
    assert k.cmd_vel == "krr/robot1/cmd_vel"
    assert k.nav_goal == "krr/robot1/nav/goal"
    assert k.nav_result == "krr/robot1/nav/result"
    assert k.belief == "krr/robot1/belief"
    assert k.dialog == "krr/robot1/dialog"
    assert k.task == "krr/robot1/task"
    assert k.knowledge == "krr/robot1/knowledge"
    assert k.request == "krr/robot1/request"
    assert k.alive("sim") == "krr/robot1/alive/sim"
    assert Keys("r2").everything == "krr/r2/**"


def test_every_message_type_has_a_key() -> None:
    assert set(SUFFIX_TYPES.values()) == set(MESSAGE_TYPES)


def test_message_type_lookup() -> None:
    assert Keys().message_type("krr/robot1/pose") is Pose
    assert message_type_of("krr/robot7/request") is DeliveryRequest
    assert message_type_of("krr/robot7/unknown") is None
    assert robot_of("krr/robot7/pose") == "robot7"
    assert robot_of("other/x") is None


@pytest.mark.parametrize("robot", ["", "a/b", "*", "r$1", "r 1"])
def test_bad_robot_id(robot: str) -> None:
    with pytest.raises(ConfigError, match="bad robot id"):
        Keys(robot)


@pytest.mark.parametrize(
    ("expr", "key", "hit"),
    [
        ("krr/**", "krr/robot1/pose", True),
        ("krr/**", "krr", True),
        ("krr/*/pose", "krr/robot1/pose", True),
        ("krr/*/pose", "krr/robot1/sim/pose", False),
        ("krr/*", "krr/robot1/pose", False),
        ("krr/**/pose", "krr/pose", True),
        ("krr/**/pose", "krr/a/b/pose", True),
        ("krr/robot1/sim/**", "krr/robot1/sim/scan", True),
        ("krr/robot$*/pose", "krr/robot12/pose", True),
        ("krr/robot$*/pose", "krr/r12/pose", False),
        ("krr/robot1/pose", "krr/robot1/pose", True),
        ("krr/robot1/pose", "krr/robot1/posed", False),
    ],
)
def test_matching(expr: str, key: str, hit: bool) -> None:
    assert matches(expr, key) is hit


@pytest.mark.parametrize("expr", ["", "a//b", "/a", "a/", "a*b", "a?b", "a#", "a/$b"])
def test_bad_expressions(expr: str) -> None:
    with pytest.raises(BadInputError, match="bad key expression"):
        check_expr(expr)


def test_published_keys_are_concrete() -> None:
    with pytest.raises(BadInputError, match="cannot contain wildcards"):
        check_key("krr/*/pose")

import json

import pytest

from bus import codec
from bus.errors import PayloadError
from bus.messages import (
    Belief,
    DeliveryRequest,
    Move,
    MoveResult,
    NavResult,
    NavStatus,
    Pose,
    Request,
    RequestProbability,
    Scan,
    TaskEvent,
    TaskOutcome,
    TaskState,
)


def pose_obj(**over: object) -> bytes:
    obj: dict[str, object] = {
        "schema": "krr.pose/1", "stamp": 1.5, "x": 1.0, "y": 2.0, "theta": 0.5, "cell": [1, 2],
    }
    obj.update(over)
    return json.dumps(obj).encode()


def test_payload_is_json_object_with_schema_and_stamp() -> None:
    data = codec.encode(Pose(stamp=1.5, x=1.0, y=2.0, theta=0.5, cell=(1, 2)))
    obj = json.loads(data)
    assert obj["schema"] == "krr.pose/1"
    assert obj["stamp"] == 1.5
    assert obj["cell"] == [1, 2]
    assert len(obj["covariance"]) == 9
    assert next(iter(obj)) == "schema"


def test_integers_accepted_for_floats_and_tuples_decoded() -> None:
    msg = codec.decode(pose_obj(x=1, stamp=2))
    assert isinstance(msg, Pose)
    assert isinstance(msg.x, float) and msg.cell == (1, 2)


def test_nested_enums_and_mappings_round_trip() -> None:
    belief = Belief(
        stamp=0.0, task_id="t1", turn=2,
        marginals={"item": {"coke": 0.7, "coffee": 0.3}},
        top=(RequestProbability(request=Request(item="coke", room="room2", person="bob"),
                                probability=0.4),),
        entropy=2.5,
    )
    assert codec.decode(codec.encode(belief)) == belief
    move = MoveResult(stamp=1.0, task_id="n1", move=Move.UP, start=(1, 1), end=(1, 2),
                      outcome="intended")
    data = codec.encode(move)
    assert json.loads(data)["move"] == "up"
    assert codec.decode(data, MoveResult) == move


@pytest.mark.parametrize(
    ("data", "match"),
    [
        (b"not json", "not JSON"),
        (b"\xff\xfe", "not UTF-8"),
        (b"[1, 2]", "expected a JSON object"),
        (b'{"stamp": 1}', "missing or non-string 'schema'"),
        (b'{"schema": "krr.nothing/1"}', "unknown schema 'krr.nothing/1'"),
        (pose_obj(cell=[1]), r"cell: expected 2 elements, got 1"),
        (pose_obj(cell=[1, 2.5]), r"cell\[1\]: expected an integer, got float 2.5"),
        (pose_obj(x="1"), "x: expected a number, got str"),
        (pose_obj(x=True), "x: expected a number, got bool"),
        (pose_obj(extra=1), "unknown field 'extra'"),
        (pose_obj(covariance=[0.0] * 4), "covariance must have 9 elements"),
        (b'{"schema": "krr.pose/1", "stamp": NaN}', "non-finite number NaN"),
        (b'{"schema": "krr.pose/1", "stamp": Infinity}', "non-finite number Infinity"),
        (b'{"schema": "krr.pose/1", "stamp": 1e999, "x": 1, "y": 1, "theta": 0, "cell": [0, 0]}',
         "non-finite"),
    ],
)
def test_bad_payloads_raise_one_line(data: bytes, match: str) -> None:
    with pytest.raises(PayloadError, match=match) as exc:
        codec.decode(data)
    assert "\n" not in str(exc.value)


def test_missing_field_is_named() -> None:
    obj = json.loads(pose_obj())
    del obj["theta"]
    with pytest.raises(PayloadError, match=r"krr\.pose/1 payload: missing field 'theta'"):
        codec.decode(json.dumps(obj))


def test_enum_value_checked() -> None:
    good = codec.encode(NavResult(stamp=0.0, task_id="a", success=False, steps=3, cost=3.0,
                                  status=NavStatus.TRUNCATED))
    bad = good.replace(b'"truncated"', b'"lost"')
    with pytest.raises(PayloadError, match="'lost' is not one of"):
        codec.decode(bad)


def test_a_request_is_an_object_of_three_names_on_the_wire_and_a_tuple_in_process() -> None:
    event = TaskEvent(stamp=1.0, task_id="d1", state=TaskState.FAILED,
                      request=Request("coke", "room2", "bob"), progress=1.0,
                      outcome=TaskOutcome.NOT_FULFILLED)
    obj = json.loads(codec.encode(event))
    assert obj["request"] == {"item": "coke", "room": "room2", "person": "bob"}
    assert (obj["state"], obj["outcome"]) == ("failed", "not fulfilled")
    back = codec.decode(codec.encode(event), TaskEvent)
    assert type(back.request) is Request and back.request == ("coke", "room2", "bob")
    assert back.state is TaskState.FAILED and back.outcome is TaskOutcome.NOT_FULFILLED
    assert back == event


def test_task_states_and_outcomes_are_checked_both_ways() -> None:
    good = json.loads(codec.encode(TaskEvent(stamp=0.0, task_id="d1", state=TaskState.DONE)))
    with pytest.raises(PayloadError, match=r"state: 'wrong_delivery' is not one of 'dialog'"):
        codec.decode(json.dumps({**good, "state": "wrong_delivery"}))
    with pytest.raises(PayloadError, match=r"outcome: expected NoneType or TaskOutcome"):
        codec.decode(json.dumps({**good, "outcome": "wrong_delivery"}))
    with pytest.raises(PayloadError, match=r"request: expected NoneType or Request, got dict"):
        codec.decode(json.dumps({**good, "request": {"item": "coke", "room": "room2"}}))
    with pytest.raises(PayloadError, match="state: expected TaskState, got str 'done'"):
        codec.encode(TaskEvent(stamp=0.0, task_id="d1", state="done"))  # type: ignore[arg-type]


def test_expected_type_mismatch() -> None:
    data = codec.encode(DeliveryRequest(stamp=0.0, text="a coke"))
    want = r"expected schema 'krr\.pose/1', got 'krr\.delivery_request/1'"
    with pytest.raises(PayloadError, match=want):
        codec.decode(data, Pose)


def test_encode_rejects_nan_and_non_messages() -> None:
    with pytest.raises(PayloadError, match=r"ranges\[1\]: non-finite"):
        codec.encode(Scan(stamp=0.0, angle_min=0.0, angle_increment=0.1, range_max=5.0,
                          ranges=(1.0, float("nan"))))
    with pytest.raises(PayloadError, match="not a bus message type"):
        codec.encode(Request(item="a", room="b", person="c"))  # type: ignore[arg-type]


def test_no_pickle_or_eval_in_codec() -> None:
    import inspect

    source = inspect.getsource(codec)
    assert "pickle" not in source.replace("No pickle", "")
    assert "eval(" not in source

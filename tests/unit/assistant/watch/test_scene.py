"""The live view's plain data: map boxes and labels, pose geometry, belief documents, log lines."""

from __future__ import annotations

import math

import pytest

from assistant.watch import scene
from bus.messages import (
    Belief,
    DialogTurn,
    NavResult,
    NavStatus,
    Pose,
    Request,
    RequestProbability,
    TaskEvent,
    TaskOutcome,
    TaskState,
)
from sim_world.office_map import load_map
from tests.fixtures.maps import corridor_map


def test_map_boxes_cover_walls_regions_and_blocking_areas_shaded_by_rate() -> None:
    office = corridor_map(length=8, br=0.5)
    boxes = scene.map_boxes(office)
    kinds = {b.kind for b in boxes}
    assert {"wall", "shop", "room", "blocking"} <= kinds
    walls = [b for b in boxes if b.kind == "wall"]
    # Every wall cell lies in exactly one wall box (10 x 3 grid, the middle row is free).
    area = sum(b.size[0] * b.size[1] for b in walls) / office.cell_size ** 2
    assert area == pytest.approx(int((~office.free).sum()))
    ba = next(b for b in boxes if b.kind == "blocking")
    assert ba.name == "ba1" and ba.rgba == scene.blocking_rgba(0.5)
    assert scene.blocking_rgba(0.9)[3] > scene.blocking_rgba(0.1)[3]
    shop = next(b for b in boxes if b.kind == "shop")
    assert shop.center[:2] == pytest.approx(office.cell_center((1, 1)))


def test_the_default_office_is_labelled_with_every_region_and_area() -> None:
    office = load_map(None)
    texts = [label.text for label in scene.map_labels(office)]
    for name in office.region_names:
        assert name in texts
    for ba in office.blocking_areas:
        assert any(t.startswith(f"{ba.name} br=") for t in texts)


def test_pose_geometry() -> None:
    qx, qy, qz, qw = scene.yaw_quaternion(math.pi / 2)
    assert (qx, qy) == (0.0, 0.0) and qz == pytest.approx(qw) == pytest.approx(math.sqrt(0.5))
    cov = scene.covariance_6x6((1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0))
    assert len(cov) == 36
    assert (cov[0], cov[1], cov[5], cov[6], cov[7], cov[11], cov[30], cov[31], cov[35]) == (
        1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0)
    assert sum(cov) == 45.0


def test_belief_document_for_a_plot_panel() -> None:
    belief = Belief(stamp=1.0, task_id="d1", turn=2,
                    marginals={"item": {"coke": 0.7, "soda": 0.3}, "room": {"room2": 1.0}},
                    top=(RequestProbability(request=Request("coke", "room2", "bob"),
                                            probability=0.6),), entropy=1.5)
    doc = scene.belief_doc(belief)
    assert doc["top1"] == 0.6 and doc["entropy"] == 1.5 and doc["turn"] == 2
    assert doc["best"] == {"item": 0.7, "room": 1.0}
    assert doc["marginals"] == {"item": {"coke": 0.7, "soda": 0.3}, "room": {"room2": 1.0}}
    assert doc["top"] == [{"request": "coke/room2/bob", "probability": 0.6}]


def test_the_belief_schema_parses_in_studio_1_48() -> None:
    # Studio 1.48's JSON-schema reader walks `properties` of every object and rejects the
    # channel if one has none; the slots of a request are named.
    def objects(node: object) -> list[dict[str, object]]:
        if not isinstance(node, dict):
            return []
        found = [node] if node.get("type") == "object" else []
        for child in (*node.get("properties", {}).values(), node.get("items")):
            found += objects(child)
        return found

    assert all(isinstance(o.get("properties"), dict) for o in objects(scene.BELIEF_SCHEMA))
    props = scene.BELIEF_SCHEMA["properties"]
    assert isinstance(props, dict)
    assert set(props["best"]["properties"]) == set(Request._fields) == set(
        scene.BELIEF_SLOTS)


def test_log_lines_for_events_only() -> None:
    turn = DialogTurn(stamp=1.0, task_id="d1", turn=1, heard="a coke", confidence=0.8,
                      observation="values", action="confirm_item", utterance="A coke?")
    line = scene.log_line(turn)
    assert line is not None and line.name == "dialog"
    assert '"a coke"' in line.text and "confirm_item" in line.text and "A coke?" in line.text
    done = TaskEvent(stamp=2.0, task_id="d1", state=TaskState.FAILED,
                     outcome=TaskOutcome.NOT_FULFILLED)
    failed = scene.log_line(done)
    assert failed is not None and failed.level == "warning" and "not fulfilled" in failed.text
    result = NavResult(stamp=3.0, task_id="d1-1", success=True, steps=12, cost=12.0,
                       status=NavStatus.SUCCEEDED)
    nav = scene.log_line(result)
    assert nav is not None and nav.level == "info" and "steps=12" in nav.text
    assert scene.log_line(Pose(stamp=0.0, x=0.0, y=0.0, theta=0.0, cell=(0, 0))) is None

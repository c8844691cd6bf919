"""`speech.calibration`: counting what was heard, the file's round trip, and bad files."""

from __future__ import annotations

import json
from pathlib import Path
from types import MappingProxyType

import pytest

from bus.errors import BadInputError
from speech.calibration import Calibration, load, measure, shipped
from speech.protocols import Observation, ObservationKind, PromptKind, Recognition, Vocabulary

VOCAB = Vocabulary(("coffee", "coke", "soda"), ("room1", "room2"), ("bob", "john"))


def _rec(kind: ObservationKind, confidence: float = 1.0, **slots: str) -> Recognition:
    return Recognition(Observation(kind, MappingProxyType(slots), confidence), "", "test")


def _measured() -> Calibration:
    values = ObservationKind.VALUES
    heard = [
        (PromptKind.REQUEST, {"item": "coke", "room": "room2"},
         _rec(values, item="coke", room="room1")),                  # item right, room other
        (PromptKind.REQUEST, {"item": "coke", "person": "bob"},
         _rec(values, 0.3, item="coke")),                           # person left out: unknown
        (PromptKind.ASK_SLOT, {"item": "soda"}, _rec(ObservationKind.YES)),  # yes_no
        (PromptKind.CONFIRM, {"item": True}, _rec(ObservationKind.YES)),     # right
        (PromptKind.CONFIRM, {"item": False}, _rec(ObservationKind.YES)),    # other
        (PromptKind.CONFIRM, {"item": True}, _rec(ObservationKind.UNKNOWN)),  # unknown
    ]
    return measure("pocketsphinx", VOCAB, heard, made="test")


def test_every_slot_of_every_file_is_counted_in_its_kind_and_bin() -> None:
    cal = _measured()
    assert cal.files == 6
    assert dict(cal.cell("request", "item").counts) == {
        "right": 2, "other": 0, "yes_no": 0, "unknown": 0}
    assert cal.cell("request", "room").counts["other"] == 1
    assert cal.cell("request", "person").counts["unknown"] == 1
    assert cal.cell("ask_slot", "item").counts["yes_no"] == 1
    confirm = cal.cell("confirm", "item")
    assert (confirm.counts["right"], confirm.counts["other"], confirm.counts["unknown"]) == (
        1, 1, 1)
    assert confirm.rate("right") == pytest.approx(1 / 3)
    assert sum(b.total for b in cal.bins) == 8
    assert cal.bins[0].total == 2  # the low-confidence request's two slots


def test_every_cell_keeps_its_counts_per_confidence_bin() -> None:
    cal = _measured()
    item = cal.cell("request", "item")
    assert item.in_bin(0).counts["right"] == 1 and item.in_bin(3).counts["right"] == 1
    assert cal.cell("request", "person").in_bin(0).counts["unknown"] == 1
    for kind, slots in cal.cells.items():
        for slot, cell in slots.items():
            assert sum(cell.in_bin(i).total for i in range(4)) == cell.total, (kind, slot)


def test_a_written_calibration_loads_back(tmp_path: Path) -> None:
    path = tmp_path / "cal.json"
    _measured().write(path)
    back = load(path)
    assert back.to_json() == _measured().to_json()
    assert back.describe() == f"{path} (measured on 6 files)"
    back.check_vocabulary(VOCAB, "here")


def _bad(tmp_path: Path, edit: object) -> Path:
    path = tmp_path / "cal.json"
    doc = _measured().to_json()
    if callable(edit):
        edit(doc)
        path.write_text(json.dumps(doc))
    else:
        path.write_text(str(edit))
    return path


def test_a_missing_file_is_one_line(tmp_path: Path) -> None:
    with pytest.raises(BadInputError, match=r"--calibration .*nope.json: no such file"):
        load(tmp_path / "nope.json")


@pytest.mark.parametrize(("edit", "says"), [
    ("{not json", "not JSON"),
    ("[1, 2]", "not a calibration"),
    (lambda d: d.update(schema="krr.other/1"), "not a calibration"),
    (lambda d: d.pop("cells"), "malformed"),
    (lambda d: d["cells"]["request"]["item"]["rates"].update(right=1.5), "outside \\[0, 1\\]"),
    (lambda d: d["cells"]["confirm"]["item"]["rates"].update(other=-0.1), "outside \\[0, 1\\]"),
    (lambda d: d["cells"]["request"]["item"]["counts"].update(right=-1), "none negative"),
    (lambda d: d["cells"]["request"]["item"]["rates"].update(right=0.5), "does not match"),
    (lambda d: d["cells"].update(shout={}), "unknown prompt kind"),
    (lambda d: d["cells"]["request"]["item"]["bins"].pop(), "bins must be 4 counts"),
    (lambda d: d["cells"]["request"]["item"]["bins"][0].update(right=-2), "none negative"),
    (lambda d: d["cells"]["request"]["item"]["bins"][3].update(right=5), "do not add up"),
])
def test_a_bad_file_is_one_line(tmp_path: Path, edit: object, says: str) -> None:
    with pytest.raises(BadInputError, match=says) as err:
        load(_bad(tmp_path, edit))
    assert "\n" not in str(err.value)


def test_a_file_without_cell_bins_still_loads(tmp_path: Path) -> None:
    def drop(d: dict) -> None:  # type: ignore[type-arg]
        for slots in d["cells"].values():
            for cell in slots.values():
                cell.pop("bins")
                cell.pop("confusion", None)  # a file that old kept no confusion either

    cal = load(_bad(tmp_path, drop))
    assert cal.cell("request", "item").bins == ()
    assert cal.cell("request", "item").in_bin(3).total == 0


def test_another_vocabulary_is_refused(tmp_path: Path) -> None:
    cal = load(_bad(tmp_path, lambda d: d))
    other = Vocabulary(("tea",), ("room1", "room2"), ("bob", "john"))
    with pytest.raises(BadInputError, match="measured for another vocabulary \\(item"):
        cal.check_vocabulary(other, "--calibration x")


def test_the_shipped_pocketsphinx_calibration_loads() -> None:
    cal = shipped("pocketsphinx")
    assert cal is not None and cal.name == "default" and cal.files > 100
    assert shipped("no-such-backend") is None


def test_value_prompts_keep_which_value_was_heard_for_which_said() -> None:
    cal = _measured()
    room = cal.cell("request", "room")
    assert dict(room.confusion) == {"room2": {"room1": (0, 0, 0, 1)}}
    assert dict(cal.cell("request", "item").confusion) == {"coke": {"coke": (1, 0, 0, 1)}}
    assert not cal.cell("confirm", "item").confusion
    assert not cal.cell("ask_slot", "item").confusion  # a yes heard: no value


def test_the_confusion_round_trips_through_the_file(tmp_path: Path) -> None:
    cal = _measured()
    path = tmp_path / "cal.json"
    cal.write(path)
    again = load(path)
    assert again.cell("request", "room").confusion == cal.cell("request", "room").confusion
    assert again.to_json() == cal.to_json()


@pytest.mark.parametrize(("edit", "message"), [
    (lambda d: d["cells"]["request"]["room"]["confusion"]["room2"].update(
        {"room1": [0, 0, 0, 2]}), "do not add up"),
    (lambda d: d["cells"]["request"]["room"]["confusion"]["room2"].update(
        {"room1": [0, 0, 1]}), "4 per pair"),
    (lambda d: d["cells"]["request"]["room"]["confusion"].update(
        {"room9": {"room1": [0, 0, 0, 0]}}), "'room9', not a value of room"),
])
def test_a_bad_confusion_is_one_line(tmp_path: Path, edit: object, message: str) -> None:
    with pytest.raises(BadInputError, match=message) as err:
        load(_bad(tmp_path, edit))
    assert "\n" not in str(err.value)

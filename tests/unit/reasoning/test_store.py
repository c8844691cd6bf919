"""The learned-state store: round trip, versions, crash safety, corrupt files, refresh rule."""

import json
import os
from fractions import Fraction
from pathlib import Path

import pytest

from bus.errors import KnowledgeError
from reasoning.store import (
    CellCounts,
    Context,
    KnowledgeStore,
    LearnedKnowledge,
    OutcomeCounts,
    pr_atoms,
)

MORNING = (("time", "morning"),)


def _learned(n: int = 10) -> LearnedKnowledge:
    return LearnedKnowledge(
        map_name="tiny_office",
        entries=(
            OutcomeCounts(Context("elevator", MORNING, "up"), (n // 2, 1, 1, n - n // 2 - 3, 1)),
            OutcomeCounts(Context("open", (), "left"), (n, 0, 0, 0, 0)),
            OutcomeCounts(Context("ba1", (), "down"), (1, 0, 0, 1, 0)),  # not known yet (M=5)
        ),
        cells=(CellCounts(MORNING, (7, 1), "up", (3, 0, 1, 1, 0)),),
        known_threshold=5,
        meta={"episodes": 4},
    )


def test_pr_atoms_are_exact_fractions_of_known_contexts() -> None:
    text = pr_atoms(_learned())
    assert '&pr { move_outcome(elevator,up,morning,intended) } = "5/10".' in text
    assert '&pr { move_outcome(open,left,none,intended) } = "10/10".' in text
    assert "veer_left) } = \"0/" not in text  # zero counts give no atom
    assert "ba1" not in text  # fewer than M samples: not known
    # back-off: elevator's other moves in the morning take the known move's frequencies
    assert '&pr { move_outcome(elevator,down,morning,intended) } = "5/10".' in text
    assert "% backoff: down in elevator (morning)" in text
    assert _learned().rates()[Context("elevator", MORNING, "up")][0] == Fraction(1, 2)


def test_round_trip_and_versions(tmp_path: Path) -> None:
    store = KnowledgeStore(tmp_path, "tiny_office")
    assert store.current_version() == 0
    empty, _ = store.load()
    assert empty.entries == ()
    saved = store.save(_learned())
    assert saved.version == 1
    loaded, text = store.load()
    assert loaded == saved
    assert text == pr_atoms(saved)
    assert store.save(_learned(20)).version == 2
    assert store.load()[0].table()[Context("open", (), "left")] == (20, 0, 0, 0, 0)


def test_old_versions_are_pruned(tmp_path: Path) -> None:
    store = KnowledgeStore(tmp_path, "tiny_office")
    for _ in range(6):
        store.save(_learned())
    names = sorted(p.name for p in store.root.glob("learned-*"))
    assert names[0].startswith("learned-000004")
    assert len(names) == 6  # three versions, two files each


@pytest.mark.parametrize("fail_at", [1, 2, 3])
def test_crash_at_any_rename_leaves_previous_version(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, fail_at: int
) -> None:
    store = KnowledgeStore(tmp_path, "tiny_office")
    first = store.save(_learned())
    real = os.replace
    calls = {"n": 0}

    def crashing(src: str, dst: str) -> None:
        calls["n"] += 1
        if calls["n"] == fail_at:
            raise OSError("simulated crash")
        real(src, dst)

    monkeypatch.setattr(os, "replace", crashing)
    with pytest.raises(OSError, match="simulated crash"):
        store.save(_learned(40))
    monkeypatch.setattr(os, "replace", real)
    loaded, text = KnowledgeStore(tmp_path, "tiny_office").load()
    assert loaded == first
    assert text == pr_atoms(first)
    assert not list(store.root.glob(".*.tmp"))  # temp files cleaned up
    assert store.save(_learned(40)).version == 2  # and the next save works


def test_crash_before_fsync_of_data_leaves_previous_version(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    store = KnowledgeStore(tmp_path, "tiny_office")
    first = store.save(_learned())

    def boom(fd: int) -> None:
        raise OSError("power cut")

    monkeypatch.setattr(os, "fsync", boom)
    with pytest.raises(OSError):
        store.save(_learned(40))
    monkeypatch.undo()
    assert store.load()[0] == first


def test_corrupt_files_are_one_line_knowledge_errors(tmp_path: Path) -> None:
    store = KnowledgeStore(tmp_path, "tiny_office")
    store.save(_learned())
    counts = next(store.root.glob("learned-*.json"))
    counts.write_text(counts.read_text().replace('"up"', '"UP"'))
    with pytest.raises(KnowledgeError, match="checksum mismatch") as exc:
        store.load()
    assert "\n" not in str(exc.value)
    store.pointer.write_text("{not json")
    with pytest.raises(KnowledgeError, match="corrupt learned-state pointer"):
        store.load()
    store.pointer.write_text(json.dumps({"schema": "krr.knowledge-store/1", "version": 1,
                                         "lp": "nope.lp", "counts": "nope.json", "sha256": {}}))
    with pytest.raises(KnowledgeError, match="unreadable"):
        store.load()


def test_refresh_rule_newer_known_estimate_replaces_older() -> None:
    old = _learned(100)
    newer = LearnedKnowledge(
        map_name="tiny_office",
        entries=(
            OutcomeCounts(Context("elevator", MORNING, "up"), (1, 2, 2, 4, 1)),  # known: replaces
            OutcomeCounts(Context("ba1", (), "down"), (1, 0, 0, 0, 0)),  # fewer: adds up
        ),
        known_threshold=5,
    )
    merged = old.merge(newer).table()
    assert merged[Context("elevator", MORNING, "up")] == (1, 2, 2, 4, 1)
    assert merged[Context("ba1", (), "down")] == (2, 0, 0, 1, 0)
    assert merged[Context("open", (), "left")] == (100, 0, 0, 0, 0)

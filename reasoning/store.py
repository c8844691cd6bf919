"""Learned knowledge on disk: P-log pr-atoms plus the R-Max counts, versioned and crash-safe.

Layout under ``<state_dir>/knowledge/<map name>/``::

    CURRENT.json             {"schema", "version", "lp", "counts", "sha256": {...}}
    learned-000007.lp        generated &pr atoms (what the reasoner reads)
    learned-000007.json      the counts they come from (what learning resumes from)

A new version is written under new file names (write a temp file, fsync, rename, fsync the
folder), and only then does ``CURRENT.json`` move to it by the same atomic rename. A crash at any
point before that last rename leaves ``CURRENT.json`` naming the previous version, whose files
were never touched. Old versions beyond the last `KEEP` are pruned after the switch.

Refresh rule (when the world changes, e.g. another blocking rate): `merge` lets the newer
session's estimate of a context replace the older one when the newer session knows that context
(at least `known_threshold` samples) or has at least as many samples as the old estimate (a
session that resumed from the stored counts always has); otherwise the counts add up. So
knowledge is refreshed context by context, never frozen by old counts, and resumed counts are
never counted twice. Per-cell counts of the newer session replace the older ones.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import tempfile
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

from bus.errors import KnowledgeError
from nav.outcomes import ACTIONS
from nav.outcomes import OUTCOMES as NAV_OUTCOMES

SCHEMA = "krr.learned/1"
POINTER_SCHEMA = "krr.knowledge-store/1"
#: Outcome classes of a move, in the order of every count vector (nav.outcomes.OUTCOMES).
OUTCOMES: tuple[str, ...] = tuple(o.value for o in NAV_OUTCOMES)
#: Move values in nav's action order.
MOVES: tuple[str, ...] = tuple(m.value for m in ACTIONS)
KEEP = 3
_SYMBOL = re.compile(r"^[a-z][A-Za-z0-9_]*$")

FactorKey = tuple[tuple[str, str], ...]


@dataclass(frozen=True, slots=True, order=True)
class Context:
    """What a move's outcome depends on: the area, the values of its factors, the move."""

    area: str
    factors: FactorKey
    """(factor name, value) pairs of the factors that affect `area`, sorted by name."""
    move: str


@dataclass(frozen=True, slots=True)
class OutcomeCounts:
    """How often each outcome (in `OUTCOMES` order) followed a move in one context."""

    context: Context
    counts: tuple[int, ...]

    @property
    def total(self) -> int:
        """Number of samples."""
        return sum(self.counts)


@dataclass(frozen=True, slots=True)
class CellCounts:
    """Raw R-Max counts of one (factor setting, cell, move): kept so learning can resume."""

    factors: FactorKey
    cell: tuple[int, int]
    move: str
    counts: tuple[int, ...]


@dataclass(frozen=True, slots=True)
class LearnedKnowledge:
    """What the robot learned: outcome counts per context (and the raw per-cell counts)."""

    map_name: str
    entries: tuple[OutcomeCounts, ...] = ()
    cells: tuple[CellCounts, ...] = ()
    known_threshold: int = 5
    """R-Max's M: a context with fewer samples is not yet known (no pr-atom is written)."""
    version: int = 0
    meta: Mapping[str, Any] = field(default_factory=dict)
    """Free-form facts about the learning runs (episodes, steps, interrupted), for reports."""
    forgotten: tuple[Context, ...] = ()
    """Contexts whose stored counts a merge drops before taking this session's (the world
    changed there: see `reasoning.learning`). Used by `merge` only; never written to disk."""

    def table(self) -> dict[Context, tuple[int, ...]]:
        """Context -> counts."""
        return {e.context: e.counts for e in self.entries}

    def known(self) -> list[OutcomeCounts]:
        """The entries with at least `known_threshold` samples, sorted by context."""
        return sorted((e for e in self.entries if e.total >= self.known_threshold),
                      key=lambda e: e.context)

    def pooled(self, known_only: bool = False) -> dict[tuple[str, FactorKey], tuple[int, ...]]:
        """Outcome counts per (area, factor values), summed over the moves, sorted.

        What reports show of the learning (`run`'s ``knowledge`` key, `learn`'s table): a
        move's outcome depends on the area far more than on its direction. Groups with no
        samples are left out.

        Args:
            known_only: Pool only the known contexts (at least `known_threshold` samples).
        """
        pooled: dict[tuple[str, FactorKey], list[int]] = {}
        for e in (self.known() if known_only else self.entries):
            acc = pooled.setdefault((e.context.area, e.context.factors), [0] * len(e.counts))
            for i, c in enumerate(e.counts):
                acc[i] += int(c)
        return {group: tuple(counts) for group, counts in sorted(pooled.items())
                if sum(counts)}

    def rates(self) -> dict[Context, tuple[Fraction, ...]]:
        """Known context -> exact outcome frequencies (what the pr-atoms say)."""
        return {e.context: tuple(Fraction(c, e.total) for c in e.counts) for e in self.known()}

    def merge(self, newer: LearnedKnowledge) -> LearnedKnowledge:
        """Combine with a newer session's counts by the refresh rule of the module docstring."""
        table = self.table()
        for ctx in newer.forgotten:
            table.pop(ctx, None)
        for e in newer.entries:
            if (e.total >= newer.known_threshold or e.context not in table
                    or e.total >= sum(table[e.context])):
                table[e.context] = e.counts
            else:
                old = table[e.context]
                table[e.context] = tuple(a + b for a, b in zip(old, e.counts, strict=True))
        cells = {(c.factors, c.cell, c.move): c.counts for c in self.cells}
        for c in newer.cells:
            cells[(c.factors, c.cell, c.move)] = c.counts
        return LearnedKnowledge(
            map_name=newer.map_name,
            entries=tuple(OutcomeCounts(k, v) for k, v in sorted(table.items())),
            cells=tuple(CellCounts(f, cell, m, v) for (f, cell, m), v in sorted(cells.items())),
            known_threshold=newer.known_threshold,
            version=self.version,
            meta=dict(newer.meta),
        )


def pr_atoms(learned: LearnedKnowledge) -> str:
    """The P-log text of the known rates: one ``&pr`` atom per context and non-zero outcome.

    Probabilities are exact fractions of the counts (so each context's atoms sum to exactly 1);
    zero-count outcomes get no atom, which P-log's semantics then rules out for that context.

    Back-off: a move not yet known in an (area, factor values) where other moves are known gets
    the pooled frequencies of those moves (marked ``backoff`` in a comment), instead of P-log's
    uniform default. This uses only what the robot learned; it assumes a move's outcome depends
    on its direction less than on the area, which the learned data can later overrule.
    """
    lines = [
        f"% Learned by R-Max (krr-assistant), map {learned.map_name}, version {learned.version}.",
        "% Generated: do not edit; the counts are in the JSON file of the same name.",
    ]
    known = learned.known()
    pooled: dict[tuple[str, FactorKey], list[int]] = {}
    moves_known: dict[tuple[str, FactorKey], set[str]] = {}
    for e in known:
        group = (e.context.area, e.context.factors)
        acc = pooled.setdefault(group, [0] * len(OUTCOMES))
        for i, c in enumerate(e.counts):
            acc[i] += c
        moves_known.setdefault(group, set()).add(e.context.move)
        lines += _context_atoms(e.context, e.counts)
    for (area, factors), counts in sorted(pooled.items()):
        for move in MOVES:
            if move not in moves_known[(area, factors)]:
                lines.append(f"% backoff: {move} in {area} ({factor_key(factors)}) from the "
                             "area's other moves")
                lines += _context_atoms(Context(area, factors, move), tuple(counts))
    return "\n".join(lines) + "\n"


def _context_atoms(ctx: Context, counts: tuple[int, ...]) -> list[str]:
    vals = factor_key(ctx.factors)
    total = sum(counts)
    return [f"&pr {{ move_outcome({ctx.area},{ctx.move},{vals},{outcome}) }} = "
            f'"{count}/{total}".'
            for outcome, count in zip(OUTCOMES, counts, strict=True) if count]


def factor_key(factors: FactorKey) -> str:
    """The P-log constant naming a combination of factor values (``morning``; ``none``).

    plingo cannot put compound terms inside theory atoms, so a context's factor values are
    joined into one constant: values of the factors sorted by name, joined by ``__``.
    """
    return "__".join(v for _, v in sorted(factors)) or "none"


def _counts_doc(learned: LearnedKnowledge) -> dict[str, Any]:
    return {
        "schema": SCHEMA,
        "version": learned.version,
        "map": learned.map_name,
        "outcomes": list(OUTCOMES),
        "known_threshold": learned.known_threshold,
        "meta": dict(learned.meta),
        "contexts": [
            {"area": e.context.area, "factors": dict(e.context.factors), "move": e.context.move,
             "counts": list(e.counts)}
            for e in learned.entries
        ],
        "cells": [
            [dict(c.factors), c.cell[0], c.cell[1], c.move, *c.counts] for c in learned.cells
        ],
    }


def _symbol(value: Any, what: str) -> str:
    if not isinstance(value, str) or not _SYMBOL.match(value):
        raise ValueError(f"{what} {value!r} is not a P-log symbol")
    return value


def _counts(values: Any) -> tuple[int, ...]:
    if (not isinstance(values, list) or len(values) != len(OUTCOMES)
            or not all(isinstance(v, int) and v >= 0 for v in values)):
        raise ValueError(f"counts {values!r} are not {len(OUTCOMES)} non-negative integers")
    return tuple(values)


def _factors(value: Any) -> FactorKey:
    if not isinstance(value, dict):
        raise ValueError(f"factors {value!r} are not an object")
    return tuple(sorted((_symbol(k, "factor"), _symbol(v, "factor value"))
                        for k, v in value.items()))


def _parse_counts(doc: Any) -> LearnedKnowledge:
    if not isinstance(doc, dict) or doc.get("schema") != SCHEMA:
        raise ValueError(f"schema is not {SCHEMA}")
    if list(doc["outcomes"]) != list(OUTCOMES):
        raise ValueError(f"outcomes {doc['outcomes']} are not {list(OUTCOMES)}")
    entries = tuple(
        OutcomeCounts(Context(_symbol(c["area"], "area"), _factors(c["factors"]),
                              _symbol(c["move"], "move")), _counts(c["counts"]))
        for c in doc["contexts"]
    )
    cells = tuple(
        CellCounts(_factors(row[0]), (int(row[1]), int(row[2])), _symbol(row[3], "move"),
                   _counts(list(row[4:])))
        for row in doc["cells"]
    )
    threshold = doc["known_threshold"]
    if not isinstance(threshold, int) or threshold < 1:
        raise ValueError(f"known_threshold {threshold!r} is not a positive integer")
    return LearnedKnowledge(str(doc["map"]), entries, cells, threshold, int(doc["version"]),
                            dict(doc.get("meta", {})))


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write(path: Path, data: bytes) -> None:
    """Write a file so a crash leaves the old or the new version (write, fsync, rename)."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    _fsync_dir(path.parent)


class KnowledgeStore:
    """The versioned learned state of one map in a state directory."""

    def __init__(self, state_dir: Path, map_name: str) -> None:
        self.map_name = map_name
        self.root = Path(state_dir) / "knowledge" / _symbol_path(map_name)

    @property
    def pointer(self) -> Path:
        """The file naming the current version."""
        return self.root / "CURRENT.json"

    def current_version(self) -> int:
        """The current version (0 when nothing was learned yet)."""
        return self._pointer()[0] if self.pointer.exists() else 0

    def _pointer(self) -> tuple[int, Path, Path, dict[str, str]]:
        try:
            doc = json.loads(self.pointer.read_text(encoding="utf-8"))
            if doc.get("schema") != POINTER_SCHEMA:
                raise ValueError(f"schema is not {POINTER_SCHEMA}")
            version = int(doc["version"])
            lp, counts = self.root / Path(doc["lp"]).name, self.root / Path(doc["counts"]).name
            sha = {str(k): str(v) for k, v in dict(doc["sha256"]).items()}
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
            raise KnowledgeError(f"{self.pointer}: corrupt learned-state pointer ({exc})"
                                 ) from None
        return version, lp, counts, sha

    def load(self) -> tuple[LearnedKnowledge, str]:
        """The current learned knowledge and its pr-atom text (empty knowledge when none).

        Raises:
            KnowledgeError: a file is missing, corrupt or does not match its checksum.
        """
        if not self.pointer.exists():
            empty = LearnedKnowledge(self.map_name)
            return empty, pr_atoms(empty)
        version, lp, counts, sha = self._pointer()
        texts: dict[str, bytes] = {}
        for path in (lp, counts):
            try:
                texts[path.name] = path.read_bytes()
            except OSError as exc:
                raise KnowledgeError(f"{path}: learned state unreadable ({exc.strerror})"
                                     ) from None
            if hashlib.sha256(texts[path.name]).hexdigest() != sha.get(path.name):
                raise KnowledgeError(f"{path}: learned state corrupt (checksum mismatch)")
        try:
            learned = _parse_counts(json.loads(texts[counts.name].decode("utf-8")))
        except (ValueError, KeyError, TypeError, IndexError) as exc:
            raise KnowledgeError(f"{counts}: corrupt learned counts ({exc})") from None
        if learned.version != version or learned.map_name != self.map_name:
            raise KnowledgeError(f"{counts}: version/map do not match {self.pointer.name}")
        return learned, texts[lp.name].decode("utf-8")

    def save(self, learned: LearnedKnowledge) -> LearnedKnowledge:
        """Write `learned` as the next version, atomically; return it with its new version."""
        self.root.mkdir(parents=True, exist_ok=True)
        version = self.current_version() + 1
        learned = LearnedKnowledge(self.map_name, learned.entries, learned.cells,
                                   learned.known_threshold, version, learned.meta)
        lp_text = pr_atoms(learned).encode("utf-8")
        counts_text = (json.dumps(_counts_doc(learned), indent=1) + "\n").encode("utf-8")
        lp = self.root / f"learned-{version:06d}.lp"
        counts = self.root / f"learned-{version:06d}.json"
        atomic_write(lp, lp_text)
        atomic_write(counts, counts_text)
        pointer = {
            "schema": POINTER_SCHEMA, "version": version, "lp": lp.name, "counts": counts.name,
            "sha256": {lp.name: hashlib.sha256(lp_text).hexdigest(),
                       counts.name: hashlib.sha256(counts_text).hexdigest()},
        }
        atomic_write(self.pointer, (json.dumps(pointer, indent=1) + "\n").encode("utf-8"))
        self._prune(version)
        return learned

    def _prune(self, version: int) -> None:
        for path in self.root.glob("learned-*.*"):
            match = re.match(r"learned-(\d+)\.(lp|json)$", path.name)
            if match and int(match.group(1)) <= version - KEEP:
                path.unlink(missing_ok=True)


def _symbol_path(name: str) -> str:
    safe = re.sub(r"[^A-Za-z0-9_.-]", "_", name)
    return safe or "map"


def entries_from_counts(rows: Iterable[tuple[Context, Iterable[int]]]) -> tuple[OutcomeCounts, ...]:
    """Sum rows of (context, counts) into sorted entries (helper for aggregation)."""
    table: dict[Context, list[int]] = {}
    for ctx, counts in rows:
        acc = table.setdefault(ctx, [0] * len(OUTCOMES))
        for i, c in enumerate(counts):
            acc[i] += int(c)
    return tuple(OutcomeCounts(k, tuple(v)) for k, v in sorted(table.items()))

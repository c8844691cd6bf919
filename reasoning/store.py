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
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from bus.errors import KnowledgeError
from nav.outcomes import ACTIONS
from nav.outcomes import OUTCOMES as NAV_OUTCOMES
from nav.rmax import chi2_critical, homogeneity_g

# The stored value types, defined with the protocols' other types and re-exported here.
from reasoning.types import CellCounts as CellCounts
from reasoning.types import Context as Context
from reasoning.types import FactorKey as FactorKey
from reasoning.types import LearnedKnowledge as LearnedKnowledge
from reasoning.types import OutcomeCounts as OutcomeCounts

SCHEMA = "krr.learned/1"
POINTER_SCHEMA = "krr.knowledge-store/1"
#: Outcome classes of a move, in the order of every count vector (nav.outcomes.OUTCOMES).
OUTCOMES: tuple[str, ...] = tuple(o.value for o in NAV_OUTCOMES)
#: Move values in nav's action order.
MOVES: tuple[str, ...] = tuple(m.value for m in ACTIONS)
KEEP = 3
_SYMBOL = re.compile(r"^[a-z][A-Za-z0-9_]*$")

def pr_atoms(learned: LearnedKnowledge) -> str:
    """The P-log text of the known rates: one ``&pr`` atom per context and non-zero outcome.

    Probabilities are exact fractions of the counts (so each context's atoms sum to exactly 1);
    zero-count outcomes get no atom, which P-log's semantics then rules out for that context.
    A known context that never saw an outcome its area's other moves saw, and whose counts do
    not differ significantly from theirs, gets the area's pooled frequencies instead (marked
    ``pooled``: `rules_out_seen`), so that chance zeros of a thin sample are not ruled out.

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
    for e in known:
        group = (e.context.area, e.context.factors)
        if rules_out_seen(e.counts, tuple(pooled[group])):
            lines.append(f"% pooled: {e.context.move} in {e.context.area} "
                         f"({factor_key(e.context.factors)}) never saw an outcome the area's "
                         "other moves saw, and its counts do not differ from theirs")
            lines += _context_atoms(e.context, tuple(pooled[group]))
        else:
            lines += _context_atoms(e.context, e.counts)
    for (area, factors), counts in sorted(pooled.items()):
        for move in MOVES:
            if move not in moves_known[(area, factors)]:
                lines.append(f"% backoff: {move} in {area} ({factor_key(factors)}) from the "
                             "area's other moves")
                lines += _context_atoms(Context(area, factors, move), tuple(counts))
    return "\n".join(lines) + "\n"


POOL_ALPHA = 1e-3
"""False-alarm rate of the test that lets a move keep an outcome rate of zero (`rules_out_seen`)."""


def rules_out_seen(counts: tuple[int, ...], group: tuple[int, ...],
                   alpha: float = POOL_ALPHA) -> bool:
    """Whether a context's rates would rule out, by chance alone, an outcome its area has.

    True when the context never saw an outcome that the other moves of its (area, factor
    values) group saw, and its counts do not differ from theirs (a G-test of homogeneity at
    false-alarm rate `alpha`). A zero count becomes a zero rate in P-log, and a planner uses a
    move whose rare outcome (a trap, about 1 % in a blocking area) is ruled out as a safe
    one: after the refresh rule forgot an area, a few dozen fresh samples often hold no trap,
    and a policy then drives that move into a wall, waiting for a veer, instead of crossing
    the area. Such a context takes its group's pooled counts instead (`pr_atoms`).
    """
    own = np.asarray(counts, dtype=np.float64)
    rest = np.asarray(group, dtype=np.float64) - own
    if rest.sum() == 0 or not ((own == 0) & (rest > 0)).any():
        return False
    g = float(homogeneity_g(own[None], rest[None])[0])
    return g <= float(chi2_critical((own + rest)[None], alpha)[0])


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

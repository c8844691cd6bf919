"""A recogniser's measured channel: what it heard, per prompt kind and slot, on recordings.

`speech-eval DIR --calibrate FILE` decodes every recording of a folder under the question it
answers and counts, per prompt kind (``request``, ``ask_slot``, ``confirm``) and slot, how often
the recogniser heard:

* ``right``: the true value of the slot (a confirmation: the true answer, yes or no);
* ``other``: another value of the slot (a confirmation: the opposite answer);
* ``yes_no``: a yes or no where a value was asked for (value prompts only);
* ``unknown``: nothing usable for the slot (a rejection, the slot left out, a value heard for
  a confirmation).

The same four counts are kept per confidence bin (`BIN_EDGES`) of the recognition, in each
cell (``bins``: what the dialog's confidence-dependent likelihoods are made of) and over all
cells together (the file's top-level ``bins``). A value prompt's cell also keeps which value
was heard for which value said (``confusion``: said -> heard -> one count per bin; its
diagonal adds up to the bins' ``right``, the rest to their ``other``), what the dialog's
confusion model is made of (`assistant.dialog.confusion`); a file written before cells kept
it loads without. The file (JSON, `SCHEMA`) names the back end,
the vocabulary it was measured on, how many files, how it was made, and the rates (count /
total of each cell) beside the counts.
`load` checks all of it: a missing or malformed file, another vocabulary or a rate outside
[0, 1] is a `BadInputError` with one line naming the problem. What the dialog makes of the
rates is `assistant.dialog.calibrated`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from bus.errors import BadInputError
from speech.protocols import SLOTS, ObservationKind, PromptKind, Recognition, Vocabulary

SCHEMA = "krr.calibration/1"
OUTCOMES = ("right", "other", "yes_no", "unknown")
"""What a recognition of one slot can be, in the file's order."""
KINDS = ("request", "ask_slot", "confirm")
"""Prompt kinds, as `speech.protocols.PromptKind` values."""
BIN_EDGES = (0.0, 0.5, 0.8, 0.95, 1.0)
"""Confidence bins: [0, 0.5), [0.5, 0.8), [0.8, 0.95), [0.95, 1]."""

Counts = dict[str, int]


@dataclass(frozen=True, slots=True)
class Cell:
    """The counts of one (prompt kind, slot) or one confidence bin, with their rates."""

    counts: Mapping[str, int]
    bins: tuple[Mapping[str, int], ...] = ()
    """A (prompt kind, slot) cell: its counts split by the confidence bin of `BIN_EDGES` the
    recognition fell in (empty in a file written before cells kept them)."""
    confusion: Mapping[str, Mapping[str, tuple[int, ...]]] = field(default_factory=dict)
    """A value prompt's cell: said value -> heard value -> recognitions per confidence bin
    (empty in a file written before cells kept it, and for confirmations)."""

    def in_bin(self, i: int) -> Cell:
        """The part of this cell in confidence bin `i` (empty when not kept)."""
        return Cell(self.bins[i] if i < len(self.bins) else dict.fromkeys(OUTCOMES, 0))

    @property
    def total(self) -> int:
        """Recognitions counted."""
        return sum(self.counts.values())

    def rate(self, outcome: str) -> float:
        """The share of `outcome` among the counts (0 for an empty cell)."""
        return self.counts.get(outcome, 0) / self.total if self.total else 0.0


@dataclass(frozen=True, slots=True)
class Calibration:
    """A measured channel: cells by prompt kind and slot, and by confidence bin."""

    asr: str
    vocabulary: Mapping[str, tuple[str, ...]]
    """Per slot its values, as measured (a run must have the same)."""
    files: int
    cells: Mapping[str, Mapping[str, Cell]]
    """kind -> slot -> cell."""
    bins: tuple[Cell, ...]
    """One per confidence bin of `BIN_EDGES` (value prompts and confirmations together)."""
    made: str = ""
    """How the recordings were made and measured (one line, for the start-up message)."""
    name: str = ""
    """Where it came from ("default" for the shipped one, else the file's path)."""

    def cell(self, kind: str, slot: str) -> Cell:
        """The cell of a kind and slot (empty when nothing was measured there)."""
        return self.cells.get(kind, {}).get(slot, Cell(dict.fromkeys(OUTCOMES, 0)))

    def describe(self) -> str:
        """``default (measured on 162 files)`` or ``FILE (measured on N files)``."""
        return f"{self.name or 'file'} (measured on {self.files} files)"

    def check_vocabulary(self, vocabulary: Vocabulary, where: str) -> None:
        """Raise BadInputError when the run's vocabulary is not the measured one."""
        for slot in SLOTS:
            have = set(vocabulary.values(slot))
            if set(self.vocabulary.get(slot, ())) != have:
                raise BadInputError(
                    f"{where}: measured for another vocabulary ({slot}: "
                    f"{', '.join(self.vocabulary.get(slot, ())) or 'none'}; this knowledge "
                    f"base has {', '.join(sorted(have))})")

    def to_json(self) -> dict[str, Any]:
        """The file's content."""
        def cell(c: Cell) -> dict[str, Any]:
            doc = {"counts": dict(c.counts), "total": c.total,
                   "rates": {o: round(c.rate(o), 6) for o in c.counts}}
            if c.bins:
                doc["bins"] = [dict(b) for b in c.bins]
            if c.confusion:
                doc["confusion"] = {said: {h: list(n) for h, n in row.items()}
                                    for said, row in c.confusion.items()}
            return doc

        return {
            "schema": SCHEMA, "asr": self.asr, "files": self.files, "made": self.made,
            "vocabulary": {s: list(v) for s, v in self.vocabulary.items()},
            "cells": {k: {s: cell(c) for s, c in slots.items()} for k, slots in self.cells.items()},
            "bins": [dict(cell(c), low=BIN_EDGES[i], high=BIN_EDGES[i + 1])
                     for i, c in enumerate(self.bins)],
        }

    def write(self, path: Path) -> None:
        """Write the file (JSON, one object)."""
        path.write_text(json.dumps(self.to_json(), indent=1) + "\n", encoding="utf-8")


def outcome(kind: PromptKind, slot: str, truth: str | bool, rec: Recognition) -> str:
    """What the recognition of one slot (or one confirmation) was (module docstring)."""
    obs = rec.observation
    if kind is PromptKind.CONFIRM:
        if obs.kind not in (ObservationKind.YES, ObservationKind.NO):
            return "unknown"
        return "right" if (obs.kind is ObservationKind.YES) == bool(truth) else "other"
    if obs.kind in (ObservationKind.YES, ObservationKind.NO):
        return "yes_no"
    heard = obs.slots.get(slot) if obs.kind is ObservationKind.VALUES else None
    if heard is None:
        return "unknown"
    return "right" if heard == truth else "other"


def confidence_bin(confidence: float) -> int:
    """The index of the bin of `BIN_EDGES` a confidence falls in."""
    c = min(max(float(confidence), 0.0), 1.0)
    for i in range(len(BIN_EDGES) - 1):
        if c < BIN_EDGES[i + 1]:
            return i
    return len(BIN_EDGES) - 2


def measure(asr: str, vocabulary: Vocabulary,
            heard: Iterable[tuple[PromptKind, Mapping[str, str | bool], Recognition]],
            made: str = "") -> Calibration:
    """Count recognitions into a calibration.

    Args:
        asr: The back end's name.
        vocabulary: The symbols the grammars were built from.
        heard: Per decoded file: the prompt kind it answered, its truth (slot -> value; a
            confirmation: its slot -> True for yes, False for no) and the recognition.
        made: How the recordings were made, for the file.
    """
    def empty() -> list[Counts]:
        return [dict.fromkeys(OUTCOMES, 0) for _ in BIN_EDGES[:-1]]

    def total(counts: Iterable[Counts]) -> Counts:
        out = dict.fromkeys(OUTCOMES, 0)
        for c in counts:
            for got, n in c.items():
                out[got] += n
        return out

    # Only the (kind, slot) x bin counts are kept: a cell is the sum of its bins and a
    # top-level bin the sum of that bin over the cells. Slots stay in first-seen order.
    cell_bins: dict[tuple[str, str], list[Counts]] = {}
    confusion: dict[tuple[str, str], dict[str, dict[str, list[int]]]] = {}
    files = 0
    for kind, truth, rec in heard:
        files += 1
        b = confidence_bin(rec.observation.confidence)
        for slot, value in truth.items():
            got = outcome(kind, slot, value, rec)
            cell_bins.setdefault((kind.value, slot), empty())[b][got] += 1
            if kind is not PromptKind.CONFIRM and got in ("right", "other"):
                said = confusion.setdefault((kind.value, slot), {}).setdefault(str(value), {})
                heard_as = str(rec.observation.slots[slot])
                said.setdefault(heard_as, [0] * (len(BIN_EDGES) - 1))[b] += 1

    def cell(key: tuple[str, str]) -> Cell:
        rows = {said: {h: tuple(n) for h, n in row.items()}
                for said, row in confusion.get(key, {}).items()}
        return Cell(total(cell_bins[key]), tuple(cell_bins[key]), rows)

    cells = {k: {s: cell((sk, s)) for (sk, s) in cell_bins if sk == k} for k in KINDS}
    return Calibration(
        asr=asr, vocabulary={s: tuple(vocabulary.values(s)) for s in SLOTS}, files=files,
        cells={k: v for k, v in cells.items() if v},
        bins=tuple(Cell(total(sb[i] for sb in cell_bins.values()))
                   for i in range(len(BIN_EDGES) - 1)),
        made=made)


def shipped(asr: str) -> Calibration | None:
    """The calibration the project ships for a back end (None: it ships none)."""
    ref = resources.files("speech").joinpath("calibrations", f"{asr}.json")
    if not ref.is_file():
        return None
    return parse(ref.read_text(encoding="utf-8"), f"the shipped {asr} calibration", "default")


def load(path: Path) -> Calibration:
    """Read and check a calibration file.

    Raises:
        BadInputError: Missing, unreadable, malformed, or rates outside [0, 1] (one line).
    """
    where = f"--calibration {path}"
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise BadInputError(f"{where}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise BadInputError(f"{where}: cannot read ({exc})") from None
    return parse(text, where, str(path))


def parse(text: str, where: str, name: str) -> Calibration:
    """A calibration from a file's text (`load`); `where` opens every error message."""
    try:
        doc = json.loads(text)
    except ValueError as exc:
        raise BadInputError(f"{where}: not JSON ({exc})") from None
    if not isinstance(doc, dict) or doc.get("schema") != SCHEMA:
        raise BadInputError(f"{where}: not a calibration (expected schema {SCHEMA!r})")
    try:
        vocab = {s: tuple(str(v) for v in doc["vocabulary"][s]) for s in SLOTS}
        cells = {str(k): {str(s): _cell(c, f"{where}: {k}/{s}") for s, c in slots.items()}
                 for k, slots in doc["cells"].items()}
        bins = tuple(_cell(c, f"{where}: bin {i}") for i, c in enumerate(doc.get("bins", [])))
        files = int(doc["files"])
        asr = str(doc["asr"])
    except BadInputError:
        raise
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise BadInputError(f"{where}: malformed ({type(exc).__name__}: {exc})") from None
    unknown = set(cells) - set(KINDS)
    if unknown:
        raise BadInputError(f"{where}: unknown prompt kind {sorted(unknown)[0]!r}")
    for k, slots in cells.items():
        for s, c in slots.items():
            named = {v for said, row in c.confusion.items() for v in (said, *row)}
            stray = named - set(vocab.get(s, ()))
            if stray:
                raise BadInputError(f"{where}: {k}/{s}: confusion names {sorted(stray)[0]!r}, "
                                    f"not a value of {s}")
    return Calibration(asr, vocab, files, cells, bins, str(doc.get("made", "")), name)


def _cell(doc: Any, where: str) -> Cell:
    counts = {str(o): int(n) for o, n in doc["counts"].items()}
    if set(counts) - set(OUTCOMES) or any(n < 0 for n in counts.values()):
        raise BadInputError(f"{where}: counts must be {', '.join(OUTCOMES)}, none negative")
    for o, r in dict(doc.get("rates", {})).items():
        r = float(r)
        if not (math.isfinite(r) and 0.0 <= r <= 1.0):
            raise BadInputError(f"{where}: rate {o} = {r} is outside [0, 1]")
    bins = tuple({str(o): int(n) for o, n in b.items()} for b in doc.get("bins", ()))
    if len(bins) not in (0, len(BIN_EDGES) - 1) or any(
            set(b) - set(OUTCOMES) or any(n < 0 for n in b.values()) for b in bins):
        raise BadInputError(f"{where}: bins must be {len(BIN_EDGES) - 1} counts of "
                            f"{', '.join(OUTCOMES)}, none negative")
    if bins and any(sum(b.get(o, 0) for b in bins) != n for o, n in counts.items()):
        raise BadInputError(f"{where}: the bins' counts do not add up to the cell's")
    cell = Cell(counts, bins, _confusion(doc.get("confusion", {}), bins, where))
    for o, r in dict(doc.get("rates", {})).items():
        if cell.total and abs(float(r) - cell.rate(o)) > 1e-3:
            raise BadInputError(f"{where}: rate {o} = {r} does not match its counts")
    return cell


def _confusion(doc: Any, bins: tuple[Counts, ...], where: str
               ) -> dict[str, dict[str, tuple[int, ...]]]:
    """A cell's ``confusion`` (said -> heard -> counts per bin), checked against its bins."""
    rows = {str(said): {str(h): tuple(int(n) for n in ns) for h, ns in row.items()}
            for said, row in doc.items()}
    n_bins = len(BIN_EDGES) - 1
    if rows and not bins:
        raise BadInputError(f"{where}: confusion without bins")
    flat = [(said, h, ns) for said, row in rows.items() for h, ns in row.items()]
    if any(len(ns) != n_bins or min(ns, default=0) < 0 for _s, _h, ns in flat):
        raise BadInputError(f"{where}: confusion counts must be {n_bins} per pair, none negative")
    for b in range(n_bins if rows else 0):
        right = sum(ns[b] for said, h, ns in flat if said == h)
        other = sum(ns[b] for said, h, ns in flat if said != h)
        if (right, other) != (bins[b].get("right", 0), bins[b].get("other", 0)):
            raise BadInputError(f"{where}: the confusion's counts in bin {b} do not add up to "
                                "its right and other")
    return rows

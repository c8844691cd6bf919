"""How well each way of reading a confidence predicts a heard value's rightness: leave-one-out.

For every value pocketsphinx heard in a calibration (request and slot-question cells), the
value is taken out of the counts, the dialog channel is rebuilt from the rest
(`assistant.dialog.calibrated.params_from`), and the accuracy it gives a value of that slot
heard in that confidence bin is scored against whether the value was right (log-loss, in nats
per value; lower is better). Rows:

* slot rate alone: the slot's pooled accuracy, the confidence unused;
* pooled bins: the slot's accuracy moved by the bin pooled over every slot (the odds rule of
  `ObservationParams.accuracy_of` without `slot_bins`);
* slot bins, shrink K: the slot's own counts in the bin, shrunk towards the pooled bins' value
  by K recognitions (`calibrated.SHRINK` is the shipped K).

    .venv/bin/python benchmarks/bench_calibration_loo.py [--calibration FILE]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from collections.abc import Callable
from pathlib import Path

from assistant.dialog.calibrated import SHRINK, VALUE_KINDS, params_from
from speech.calibration import BIN_EDGES, Calibration, Cell, load, shipped


def without_one(cal: Calibration, kind: str, slot: str, b: int, outcome: str) -> Calibration:
    """The calibration with one recognition of (kind, slot, bin, outcome) taken out."""
    cell = cal.cell(kind, slot)
    counts = dict(cell.counts)
    counts[outcome] -= 1
    bins = [dict(x) for x in cell.bins]
    bins[b][outcome] -= 1
    cells = {k: dict(v) for k, v in cal.cells.items()}
    cells[kind][slot] = Cell(counts, tuple(bins))
    return dataclasses.replace(cal, cells=cells)


Estimate = Callable[[Calibration, str, float], float]
"""(calibration without the value, slot, confidence) -> the accuracy it gives the value."""


@dataclasses.dataclass(frozen=True, slots=True)
class LeftOut:
    """The `m` recognitions of one (kind, slot, bin, outcome), scored as one left out."""

    cal: Calibration
    """The calibration without one of them (`without_one`)."""
    slot: str
    confidence: float
    """The bin's midpoint."""
    right: bool
    m: int


def left_out(cal: Calibration) -> list[LeftOut]:
    """Every value of `cal` left out in turn, built once for all the estimates."""
    out = []
    for kind in VALUE_KINDS:
        for slot in cal.cells.get(kind, {}):
            for b, counts in enumerate(cal.cell(kind, slot).bins):
                mid = (BIN_EDGES[b] + BIN_EDGES[b + 1]) / 2
                for outcome in ("right", "other"):
                    m = counts.get(outcome, 0)
                    if m:
                        out.append(LeftOut(without_one(cal, kind, slot, b, outcome), slot, mid,
                                           outcome == "right", m))
    return out


def log_loss(cases: list[LeftOut], estimate: Estimate) -> tuple[float, int]:
    """(mean log-loss in nats, values scored) of `estimate` over the left-out `cases`."""
    total, n = 0.0, 0
    for case in cases:
        acc = estimate(case.cal, case.slot, case.confidence)
        total += -case.m * math.log(acc if case.right else 1.0 - acc)
        n += case.m
    return total / n, n


def slot_alone(cal: Calibration, slot: str, c: float) -> float:
    return params_from(cal).accuracy_of(slot)


def pooled_bins(cal: Calibration, slot: str, c: float) -> float:
    return dataclasses.replace(params_from(cal), slot_bins=()).accuracy_of(slot, c)


def slot_bins(k: float) -> Estimate:
    def estimate(cal: Calibration, slot: str, c: float) -> float:
        return params_from(cal, shrink=k).accuracy_of(slot, c)
    return estimate


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calibration", type=Path, help="calibration file (default: the shipped "
                    "pocketsphinx one)")
    args = ap.parse_args()
    cal = load(args.calibration) if args.calibration else shipped("pocketsphinx")
    if cal is None:
        print("no shipped pocketsphinx calibration", file=sys.stderr)
        return 2
    rows: list[tuple[str, Estimate]] = [("slot rate alone", slot_alone),
                                        ("pooled bins", pooled_bins)]
    rows += [(f"slot bins, shrink {k}" + (" (shipped)" if k == SHRINK else ""), slot_bins(k))
             for k in (2, 5, 10, 20, 40)]
    cases = left_out(cal)
    print(f"calibration: {cal.describe()}\n")
    print("| estimate | log-loss per value (nats) | values |")
    print("|---|---|---|")
    for name, estimate in rows:
        loss, n = log_loss(cases, estimate)
        print(f"| {name} | {loss:.4f} | {n} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())

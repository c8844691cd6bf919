"""The dialog's observation channel from a measured calibration, with a floor.

`speech.calibration` counts what the recogniser heard per prompt kind, slot and confidence
bin. The dialog POMDP's channel (`ObservationParams`) has a value channel (general questions
and every slot of the opening request) and a confirmation channel, each pooled over slots,
with per-slot rates and confidence bins beside them:

* value channel: the ``request`` and ``ask_slot`` cells; ``right`` and ``other`` give
  `value_accuracy`, ``yes_no`` and ``unknown`` (nothing usable for the slot) give
  `value_unknown`; the same over one slot's cells gives its `slot_accuracy` and
  `slot_unknown` (a slot the recogniser hears worse is trusted less);
* confirmation channel: the ``confirm`` cells; ``right`` and ``other`` give
  `confirm_accuracy`, ``unknown`` gives `confirm_unknown`. The yes/no words are the same
  whatever the slot confirmed, so this channel has no per-slot rates;
* confidence bins: per bin of `speech.calibration.BIN_EDGES`, the accuracy of the values (or
  yes/noes) heard with a confidence in it, over every slot (`value_bins`, `confirm_bins`);
* per-slot confidence bins (`slot_bins`): the same per slot of the value channel. A slot's
  bin holds few recognitions, so its accuracy is shrunk towards what the pooled bins say of
  it (the slot's accuracy moved by the pooled bin, `ObservationParams.accuracy_of`): ``(right
  + SHRINK * prior) / (heard + SHRINK)``, a Beta prior worth `SHRINK` recognitions. It is
  bounded by the floor like every rate (at most ``1 - FLOOR``) unless the pooled rule already
  trusts the bin more (a clear item: the slot's 98.6 % moved by the top bin's 99 % is 99.8 %):
  a slot's own counts in a bin can lower the trust the pooled bins give it, and raise it only
  up to the floor.

* confusion (`confusion`): per slot, which value was heard for which value said, per
  confidence bin, pooled over the value prompts; the belief update shares a wrong hearing
  among the other values as these counts say, smoothed towards the uniform share of the
  rates above by a strength chosen by leave-one-out log-loss over the calibration's own values
  heard (`assistant.dialog.confusion`). A file without the counts keeps the uniform share.

Each of the three rates (right, other, unusable) of every one of these is raised to at least
`FLOOR` before it is used (then renormalised), so no observation is impossible: a recogniser
that heard every recording right still gets a small chance of mishearing, and one misheard
word can never drive a request's belief to zero. A slot measured on fewer than `MIN_COUNT`
recognitions keeps the pooled rates; a bin with fewer than `MIN_COUNT` values heard in it is
left out, so its recognitions get the slot's pooled accuracy.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable

from assistant.dialog.confusion import FLOOR, LooRow, SlotConfusion, best_strength, loo_table
from assistant.dialog.pomdp import ObservationParams
from speech.calibration import BIN_EDGES, OUTCOMES, Calibration, Cell
from speech.protocols import SLOTS

MIN_COUNT = 20
"""Fewest recognitions a slot's rates, or values heard a confidence bin's accuracy, are taken
from; a thinner cell falls back to the pooled one. At 20 one error moves a rate by 5 %."""

SHRINK = 5
"""Recognitions the pooled estimate of a slot's confidence bin is worth against the slot's own
counts in that bin (`slot_bins`). Chosen by the leave-one-out log-loss of right and wrong over
the values heard in the shipped calibration (`benchmarks/bench_calibration_loo.py`; the figures
are in docs/calibration.md)."""

VALUE_KINDS = ("request", "ask_slot")
"""The prompt kinds whose cells make the value channel."""


def floored(right: float, other: float, unusable: float, floor: float = FLOOR
            ) -> tuple[float, float, float]:
    """The three rates, each at least `floor`, renormalised to sum 1."""
    rates = [max(float(r), floor) for r in (right, other, unusable)]
    total = sum(rates)
    return rates[0] / total, rates[1] / total, rates[2] / total


def params_from(calibration: Calibration, floor: float = FLOOR, shrink: float = SHRINK,
                strength: float | None = None) -> ObservationParams:
    """The dialog channel a calibration measured (module docstring).

    `strength` is the confusion counts' smoothing (None: the leave-one-out choice,
    `confusion_table`).
    """
    value = _pool(calibration.cell(k, s) for k in VALUE_KINDS for s in SLOTS)
    confirm = _pool(calibration.cell("confirm", s) for s in SLOTS)
    v_acc, v_unk = _channel(value, floor)
    c_acc, c_unk = _channel(confirm, floor)
    slot_acc, slot_unk = [], []
    for slot in SLOTS:
        counts = _pool(calibration.cell(k, slot) for k in VALUE_KINDS)
        if sum(counts.values()) >= MIN_COUNT:
            acc, unk = _channel(counts, floor)
            slot_acc.append((slot, acc))
            slot_unk.append((slot, unk))
    pooled = ObservationParams(
        value_accuracy=v_acc, value_unknown=v_unk, confirm_accuracy=c_acc,
        confirm_unknown=c_unk, slot_accuracy=tuple(slot_acc), slot_unknown=tuple(slot_unk),
        value_bins=_bins(calibration, VALUE_KINDS, floor),
        confirm_bins=_bins(calibration, ("confirm",), floor))
    rule = dataclasses.replace(pooled, slot_bins=_slot_bins(calibration, pooled, floor, shrink))
    confusions = confusion_of(calibration)
    if strength is None:
        strength = best_strength(loo_table(confusions, _rule_accuracy(rule, confusions)))
    return dataclasses.replace(rule, confusion=confusions, confusion_strength=strength)


def confusion_of(calibration: Calibration) -> tuple[SlotConfusion, ...]:
    """Per slot with counts, its (said, heard, bin) counts over the value prompts."""
    out = []
    n_bins = len(BIN_EDGES) - 1
    for slot in SLOTS:
        values = tuple(calibration.vocabulary.get(slot, ()))
        where = {v: i for i, v in enumerate(values)}
        counts = [[[0] * len(values) for _ in values] for _ in range(n_bins)]
        seen = False
        for kind in VALUE_KINDS:
            for said, row in calibration.cell(kind, slot).confusion.items():
                for heard, ns in row.items():
                    for b, n in enumerate(ns):
                        counts[b][where[said]][where[heard]] += n
                        seen = seen or n > 0
        if seen:
            out.append(SlotConfusion(slot, values, BIN_EDGES, tuple(
                tuple(tuple(r) for r in mat) for mat in counts)))
    return tuple(out)


def confusion_table(calibration: Calibration, floor: float = FLOOR, shrink: float = SHRINK
                    ) -> tuple[tuple[LooRow, ...], float]:
    """The leave-one-out table of the confusion strengths and the one chosen."""
    params = params_from(calibration, floor, shrink, strength=float("inf"))
    table = loo_table(params.confusion, _rule_accuracy(params, params.confusion))
    return table, best_strength(table)


def _rule_accuracy(params: ObservationParams, confusions: Iterable[SlotConfusion]
                   ) -> list[list[float]]:
    """Per slot and bin, the rule's accuracy of a value heard in it (the bin's midpoint)."""
    return [[params.accuracy_of(c.slot, (c.edges[i] + c.edges[i + 1]) / 2)
             for i in range(len(c.edges) - 1)] for c in confusions]


def _slot_bins(calibration: Calibration, pooled: ObservationParams, floor: float,
               shrink: float) -> tuple[tuple[str, float, float, float], ...]:
    """Per measured slot and bin with a value heard: its shrunk accuracy (module docstring)."""
    out = []
    for slot, _acc in pooled.slot_accuracy:
        for i in range(len(BIN_EDGES) - 1):
            counts = _pool(calibration.cell(k, slot).in_bin(i) for k in VALUE_KINDS)
            heard = counts["right"] + counts["other"]
            if heard == 0:
                continue
            low, high = BIN_EDGES[i], BIN_EDGES[i + 1]
            prior = pooled.accuracy_of(slot, (low + high) / 2)
            acc = (counts["right"] + shrink * prior) / (heard + shrink)
            out.append((slot, low, high, min(max(acc, floor), max(1.0 - floor, prior))))
    return tuple(out)


def _pool(cells: Iterable[Cell]) -> dict[str, int]:
    out = dict.fromkeys(OUTCOMES, 0)
    for cell in cells:
        for o, n in cell.counts.items():
            out[o] += n
    return out


def _channel(counts: dict[str, int], floor: float) -> tuple[float, float]:
    """(accuracy of a heard value, rate of nothing usable), floored."""
    right, other, unusable = floored(*_rates(counts), floor=floor)
    return right / (right + other), unusable


def _bins(calibration: Calibration, kinds: tuple[str, ...], floor: float
          ) -> tuple[tuple[float, float, float], ...]:
    out = []
    for i in range(len(BIN_EDGES) - 1):
        counts = _pool(calibration.cell(k, s).in_bin(i) for k in kinds for s in SLOTS)
        if counts["right"] + counts["other"] >= MIN_COUNT:
            out.append((BIN_EDGES[i], BIN_EDGES[i + 1], _channel(counts, floor)[0]))
    return tuple(out)


def _rates(counts: dict[str, int]) -> tuple[float, float, float]:
    total = sum(counts.values())
    if total == 0:  # nothing measured: no information, every outcome alike
        return (1 / 3, 1 / 3, 1 / 3)
    return (counts["right"] / total, counts["other"] / total,
            (counts["yes_no"] + counts["unknown"]) / total)

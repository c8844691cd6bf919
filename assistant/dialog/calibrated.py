"""The dialog's observation channel from a measured calibration, with a floor.

`speech.calibration` counts what the recogniser heard per prompt kind and slot. The dialog
POMDP's channel (`ObservationParams`) has one value channel (general questions and every slot
of the opening request) and one confirmation channel, so the cells are pooled by their counts:

* value channel: the ``request`` and ``ask_slot`` cells of every slot; ``right`` and ``other``
  give `value_accuracy`, ``yes_no`` and ``unknown`` (nothing usable for the slot) give
  `value_unknown`;
* confirmation channel: the ``confirm`` cells; ``right`` and ``other`` give
  `confirm_accuracy`, ``unknown`` gives `confirm_unknown`.

Each of the three rates (right, other, unusable) is raised to at least `FLOOR` before the
channel is formed (then renormalised), so no observation is impossible: a recogniser that heard
every recording right still gets a small chance of mishearing, and one misheard word can never
drive a request's belief to zero.
"""

from __future__ import annotations

from assistant.dialog.pomdp import ObservationParams
from speech.calibration import Calibration
from speech.protocols import SLOTS

FLOOR = 0.01
"""Least rate of each outcome (right, other, unusable) of a channel: 1 %, about one file in a
hundred, under what a folder of a few dozen recordings per cell can rule out. At 2 % the clean
recordings' delivery asks a third question (docs/calibration.md)."""


def floored(right: float, other: float, unusable: float, floor: float = FLOOR
            ) -> tuple[float, float, float]:
    """The three rates, each at least `floor`, renormalised to sum 1."""
    rates = [max(float(r), floor) for r in (right, other, unusable)]
    total = sum(rates)
    return rates[0] / total, rates[1] / total, rates[2] / total


def params_from(calibration: Calibration, floor: float = FLOOR) -> ObservationParams:
    """The dialog channel a calibration measured (module docstring)."""
    value = {o: 0 for o in ("right", "other", "yes_no", "unknown")}
    confirm = dict(value)
    for kind, into in (("request", value), ("ask_slot", value), ("confirm", confirm)):
        for slot in SLOTS:
            for o, n in calibration.cell(kind, slot).counts.items():
                into[o] += n
    v_right, v_other, v_unk = floored(*_rates(value), floor=floor)
    c_right, c_other, c_unk = floored(*_rates(confirm), floor=floor)
    return ObservationParams(
        value_accuracy=v_right / (v_right + v_other), value_unknown=v_unk,
        confirm_accuracy=c_right / (c_right + c_other), confirm_unknown=c_unk)


def _rates(counts: dict[str, int]) -> tuple[float, float, float]:
    total = sum(counts.values())
    if total == 0:  # nothing measured: no information, every outcome alike
        return (1 / 3, 1 / 3, 1 / 3)
    return (counts["right"] / total, counts["other"] / total,
            (counts["yes_no"] + counts["unknown"]) / total)

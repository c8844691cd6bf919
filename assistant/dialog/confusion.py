"""A slot's measured confusions, smoothed towards the per-slot accuracy rule.

The accuracy rule (`pomdp.heard_value_likelihood` without counts) says: a value said is
heard as itself with the slot's accuracy ``a`` (of the recognition's confidence bin), and as
each of the other ``m - 1`` values with ``(1 - a) / (m - 1)``. A calibration also counts which
value was heard for which value said, per confidence bin (`speech.calibration`), and
pocketsphinx's mistakes are not uniform: "room three" is heard as "room two" far more often
than as "room five", and some values are misheard more often than others. The confusion model
smooths both towards the rule, each with a Dirichlet prior worth `strength` recognitions:

    a(s)                          = clip((C(s, s, bin) + k a) / (C(s, bin) + k))
    P(heard = s | said = s, bin)  = a(s)
    P(heard = h | said = s, bin)  = (1 - a(s)) (W(s, h, bin) + k / (m - 1)) / (W(s, bin) + k)

with ``C(s, bin)`` the values heard for ``s`` in that bin, ``W(s, h, bin)`` the times it was
heard as ``h != s`` and ``W(s, bin)`` all its mistakes there. ``clip`` keeps a value's accuracy
within the floor (`FLOOR` to ``1 - FLOOR``, or the rule's own accuracy where that is already
outside), as every rate of the calibrated channel is: a value heard right in every one of a few
dozen recordings is not taken to be never misheard, and a hearing never counted keeps a share
of the floored ``1 - a(s)``. Without a confidence the counts of every bin are pooled and ``a``
is the slot's pooled accuracy (what the policy plans on). Each row sums to 1 over the heard
values, and at ``k = inf`` (or with no counts for ``s``) it is the rule exactly, so a
calibration without confusion counts gives today's channel.

`strength` is chosen per calibration by leave-one-out log-loss (`loo_table`,
`assistant.dialog.calibrated.params_from`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

FLOOR = 0.01
"""Least rate of each outcome (right, other, unusable) of a calibrated channel, and of a
value's accuracy here: 1 %, about one file in a hundred, under what a folder of a few dozen
recordings per cell can rule out (docs/calibration.md; `assistant.dialog.calibrated` uses it)."""

STRENGTHS = (0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, math.inf)
"""The smoothing strengths leave-one-out chooses among (`inf`: the accuracy rule alone)."""


@dataclass(frozen=True, slots=True)
class SlotConfusion:
    """Counts of (said, heard, confidence bin) for one slot's value prompts."""

    slot: str
    values: tuple[str, ...]
    """The slot's values, the order of `counts`' said and heard axes."""
    edges: tuple[float, ...]
    """Confidence bin edges (`speech.calibration.BIN_EDGES`); the top bin includes its top."""
    counts: tuple[tuple[tuple[int, ...], ...], ...]
    """[bin][said][heard]: recognitions of each said value heard as each value."""

    def matrix(self, confidence: float | None = None) -> npt.NDArray[np.int64]:
        """[said, heard] counts of the bin of `confidence` (every bin pooled when None)."""
        arr = np.asarray(self.counts, dtype=np.int64).reshape(
            len(self.edges) - 1, len(self.values), len(self.values))
        if confidence is None:
            return np.asarray(arr.sum(axis=0), dtype=np.int64)
        return np.asarray(arr[bin_of(self.edges, confidence)], dtype=np.int64)


def bin_of(edges: Sequence[float], confidence: float) -> int:
    """The index of the bin of `edges` a confidence falls in (clipped to [0, 1])."""
    c = min(max(float(confidence), 0.0), 1.0)
    for i in range(len(edges) - 1):
        if c < edges[i + 1]:
            return i
    return len(edges) - 2


def rule_column(m: int, heard: int, accuracy: float) -> FloatArray:
    """[m] P(heard | said = each value) under the accuracy rule."""
    if m == 1:
        return np.ones(1)
    col = np.full(m, (1.0 - accuracy) / (m - 1))
    col[heard] = accuracy
    return col


def _clip(accuracy: float, rule: float) -> float:
    return min(max(accuracy, min(rule, FLOOR)), max(rule, 1.0 - FLOOR))


def smoothed_accuracy(right: float, said: float, rule: float, strength: float) -> float:
    """A said value's accuracy from its counts, smoothed towards the rule's and floored."""
    return _clip((right + strength * rule) / (said + strength), rule)


def smoothed_column(counts: npt.NDArray[np.int64], heard: int, rule: FloatArray,
                    strength: float) -> FloatArray:
    """[m] P(heard | said = each value), the counts smoothed towards `rule` (module docstring).

    Args:
        counts: [said, heard] recognitions.
        heard: Index of the heard value.
        rule: [m] the rule's P(heard | said) for each said value.
        strength: Recognitions the rule is worth (> 0; `inf`: the rule).
    """
    m = len(rule)
    if math.isinf(strength) or m < 2:
        return np.asarray(rule, dtype=np.float64)
    a = float(rule[heard])
    said = counts.sum(axis=1)
    right = np.diag(counts)
    col = np.empty(m)
    for s in range(m):
        acc = smoothed_accuracy(float(right[s]), float(said[s]), a, strength)
        if s == heard:
            col[s] = acc
        else:
            wrong = float(said[s] - right[s])
            col[s] = (1.0 - acc) * (counts[s, heard] + strength / (m - 1)) / (wrong + strength)
    return col


def column(confusion: SlotConfusion | None, values: Sequence[str], heard: str, accuracy: float,
           strength: float, confidence: float | None = None) -> FloatArray:
    """[m] P(heard | said = each of `values`), in the order of `values`.

    `accuracy` is the rule's (the slot's, at `confidence`). Said or heard values the counts do
    not name count nothing (the rule alone for them).
    """
    m = len(values)
    j = list(values).index(heard)
    rule = rule_column(m, j, accuracy)
    if confusion is None or math.isinf(strength) or m == 1:
        return rule
    where = {v: i for i, v in enumerate(confusion.values)}
    src = confusion.matrix(confidence)
    idx = np.array([where.get(v, -1) for v in values], dtype=np.int64)
    counts = np.zeros((m, m), dtype=np.int64)
    known = idx >= 0
    counts[np.ix_(known, known)] = src[np.ix_(idx[known], idx[known])]
    return smoothed_column(counts, j, rule, strength)


@dataclass(frozen=True, slots=True)
class LooRow:
    """One strength's leave-one-out score."""

    strength: float
    log_loss: float
    """Mean -ln P(heard | said, bin) per value heard, in nats (lower is better)."""
    values: int
    """Values heard that were scored."""


def loo_table(confusions: Sequence[SlotConfusion], accuracy: Sequence[Sequence[float]],
              strengths: Sequence[float] = STRENGTHS) -> tuple[LooRow, ...]:
    """Leave-one-out log-loss of each strength over every value heard in the counts.

    Each recognition (said s, heard h, bin b) is taken out of the counts and predicted from
    the rest by the module docstring's model. The rule's accuracy is the calibration's, from
    all the counts (a small in-sample advantage to the rule, the ``inf`` row: the choice leans
    towards the rule).

    Args:
        confusions: One per slot.
        accuracy: Per slot, per bin, the rule's accuracy of a value heard in that bin.
        strengths: Those to score.
    """
    rows = []
    for k in strengths:
        total, n = 0.0, 0
        for conf, accs in zip(confusions, accuracy, strict=True):
            m = len(conf.values)
            if m < 2:
                continue
            for b, mat in enumerate(np.asarray(conf.counts, dtype=np.int64)):
                said, right = mat.sum(axis=1), np.diag(mat)
                a = accs[b]
                for s, h in zip(*np.nonzero(mat), strict=True):
                    c = int(mat[s, h])
                    if math.isinf(k):
                        p = a if s == h else (1.0 - a) / (m - 1)
                    elif s == h:
                        p = smoothed_accuracy(right[s] - 1.0, said[s] - 1.0, a, k)
                    else:
                        acc = smoothed_accuracy(float(right[s]), said[s] - 1.0, a, k)
                        wrong = said[s] - right[s] - 1.0
                        p = (1.0 - acc) * (c - 1 + k / (m - 1)) / (wrong + k)
                    total += -c * math.log(max(p, 1e-300))
                    n += c
        rows.append(LooRow(float(k), total / n if n else 0.0, n))
    return tuple(rows)


def best_strength(table: Sequence[LooRow]) -> float:
    """The strength of lowest leave-one-out log-loss (ties: the larger, nearer the rule)."""
    if not table or table[0].values == 0:
        return math.inf
    return min(table, key=lambda r: (round(r.log_loss, 12), -r.strength)).strength


def format_table(table: Sequence[LooRow], chosen: float) -> str:
    """The table as Markdown rows (strength, log-loss, values), the chosen one marked."""
    lines = ["| strength k | leave-one-out log-loss (nats per value heard) | values |",
             "|---|---|---|"]
    for r in table:
        name = "inf (accuracy rule)" if math.isinf(r.strength) else f"{r.strength:g}"
        mark = " (chosen)" if r.strength == chosen else ""
        lines.append(f"| {name}{mark} | {r.log_loss:.4f} | {r.values} |")
    return "\n".join(lines)

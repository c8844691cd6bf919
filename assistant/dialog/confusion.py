"""A slot's measured confusions, smoothed towards the per-slot accuracy rule.

The accuracy rule (`pomdp.heard_value_likelihood` without counts) says: a value said is
heard as itself with the slot's accuracy ``a`` (of the recognition's confidence bin), and as
each of the other ``m - 1`` values with ``(1 - a) / (m - 1)``. A calibration also counts which
value was heard for which value said, per confidence bin (`speech.calibration`), and
pocketsphinx's mistakes are not uniform: "room three" is heard as "room two" far more often
than as "room five". The confusion model mixes the two, a Dirichlet prior worth `strength`
recognitions centred on the rule:

    P(heard = h | said = s, bin) = (C(s, h, bin) + k rule(h | s, bin)) / (C(s, bin) + k)

with ``C(s, bin)`` the values heard for ``s`` in that bin. Without a confidence the counts of
every bin are pooled and the rule is the slot's pooled accuracy (what the policy plans on). Each
row sums to 1 over the heard values, and at ``k = inf`` (or with no counts for ``s``) it is the
rule exactly, so a calibration without confusion counts gives today's channel.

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


def smoothed_column(counts: npt.NDArray[np.int64], heard: int, rule: FloatArray,
                    strength: float) -> FloatArray:
    """[m] P(heard | said = each value): counts smoothed towards `rule` (module docstring).

    Args:
        counts: [said, heard] recognitions.
        heard: Index of the heard value.
        rule: [m] the rule's P(heard | said) for each said value.
        strength: Recognitions the rule is worth (> 0; `inf`: the rule).
    """
    if math.isinf(strength):
        return np.asarray(rule, dtype=np.float64)
    said = counts.sum(axis=1).astype(np.float64)
    return np.asarray((counts[:, heard] + strength * rule) / (said + strength), dtype=np.float64)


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
    the rest: ``(C(s, h, b) - 1 + k rule(h | s, b)) / (C(s, b) - 1 + k)``. The rule's accuracy
    is the calibration's, from all the counts (a small in-sample advantage to the rule, the
    ``inf`` row: the choice leans towards the rule).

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
                said = mat.sum(axis=1)
                for s, h in zip(*np.nonzero(mat), strict=True):
                    c = int(mat[s, h])
                    rule = float(rule_column(m, int(h), accs[b])[s])
                    p = rule if math.isinf(k) else (c - 1 + k * rule) / (said[s] - 1 + k)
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

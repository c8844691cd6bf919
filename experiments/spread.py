"""The spread over solver seeds: the dialog policy solved N times, the environment fixed.

The point-based solver (`assistant.dialog.policy.compute_policy`) draws its belief points from
the generator it is given, so two solver seeds give two policies of one model. `bench table1
--solver-seeds N` and `bench caution --solver-seeds N` solve every policy with solver seeds
0..N-1 (`solver_rng`; 0 is the draw the benches use without the option) while the learning,
the true requests and the people's draws keep their seeds, and report each cell's mean over
the solves with their sample standard deviation (`Spread`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats


def solver_rng(seed: int, stream: int, solver_seed: int = 0) -> np.random.Generator:
    """The solver's generator for `solver_seed` of the experiment seed's `stream`.

    Solver seed 0 is `default_rng([seed, stream])`, the benches' draw without the option, so
    their default output is unchanged; solver seed j > 0 is `default_rng([seed, stream, j])`.
    """
    if solver_seed < 0:
        raise ValueError(f"solver seed must be >= 0, not {solver_seed}")
    key = [seed, stream] if solver_seed == 0 else [seed, stream, solver_seed]
    return np.random.default_rng(key)


@dataclass(frozen=True, slots=True)
class Spread:
    """One cell over n solver seeds."""

    mean: float
    sd: float
    """Sample standard deviation over the solver seeds (ddof 1; 0 for one seed)."""
    ci95: float
    """Half-width of the 95 % Student-t interval of the mean, t(.975, n-1) sd / sqrt(n)
    (0 for one seed)."""
    n: int

    def text(self, digits: int = 3) -> str:
        """`mean ± sd` with `digits` decimals."""
        return f"{self.mean:.{digits}f} ± {self.sd:.{digits}f}"


def ci95_factor(n: int) -> float:
    """t(.975, n-1) / sqrt(n): the 95 % interval of a mean of `n` values is ± this many sd."""
    if n < 2:
        raise ValueError(f"an interval needs at least 2 values, not {n}")
    return float(stats.t.ppf(0.975, n - 1)) / math.sqrt(n)


def spread_note(n: int, cells: str, rest: str) -> str:
    """The note of a `--solver-seeds n` table: its seeds, what a cell is, the 95 % interval.

    `cells`: what a cell and its sd are (up to the interval's parenthesis); `rest`: what
    follows that parenthesis (the table's other columns).
    """
    return (f"**Over {n} solver seeds** (0..{n - 1}; 0 is the default solve): {cells} (the 95 % "
            f"interval of the mean is ± {ci95_factor(n):.2f} sd for {n} seeds: `_ci95` in the "
            f"JSON){rest}")


def spread(values: Sequence[float]) -> Spread:
    """Mean, standard deviation and 95 % interval of `values` (one per solver seed)."""
    x = np.asarray(values, dtype=np.float64)
    if x.size == 0:
        raise ValueError("spread of no values")
    if x.size == 1:
        return Spread(float(x[0]), 0.0, 0.0, 1)
    sd = float(x.std(ddof=1))
    return Spread(float(x.mean()), sd, ci95_factor(x.size) * sd, int(x.size))


def aggregate(runs: Sequence[Sequence[Mapping[str, Any]]], by: Sequence[str],
              keys: Sequence[str]) -> list[dict[str, Any]]:
    """One row per cell of `runs` (one row list per solver seed, matched on the `by` keys).

    Each of `keys` becomes its mean over the runs, `KEY_sd` its standard deviation and
    `KEY_ci95` the half-width of its 95 % interval (`spread`); the `by` keys are kept and the
    cells keep the first run's order. A cell missing from a run, or a key missing from a cell,
    is a bug of the caller (KeyError).
    """
    if not runs:
        raise ValueError("aggregate of no runs")

    def cell(row: Mapping[str, Any]) -> tuple[Any, ...]:
        return tuple(row[k] for k in by)

    index = [{cell(r): r for r in rows} for rows in runs]
    out: list[dict[str, Any]] = []
    for first in runs[0]:
        c = cell(first)
        row: dict[str, Any] = {k: first[k] for k in by}
        for key in keys:
            s = spread([float(ix[c][key]) for ix in index])
            row[key], row[f"{key}_sd"], row[f"{key}_ci95"] = s.mean, s.sd, s.ci95
        out.append(row)
    return out

"""The shape every benchmark shares: its context in, its result out, and how results are written.

Outputs follow DESIGN.md: `DIR/NAME.json` (one object with experiment, seed, trials, wall_s, rows,
paper), `DIR/NAME.md` (the Markdown table, ours beside the paper's) and plots `DIR/NAME*.png`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from assistant.settings import CommonSettings, DialogKind
from reasoning.store import atomic_write

Row = Mapping[str, Any]


@dataclass(frozen=True, slots=True)
class BenchContext:
    """Everything an experiment needs from the command line."""

    settings: CommonSettings
    trials: int
    out_dir: Path
    progress: bool
    """Show tqdm progress bars (off with --json or when stderr is not a terminal in CI)."""
    trap: float | None = None
    """`--trap`: the walkers' trap share instead of the map's (dialog experiments only)."""
    solver_seeds: int = 1
    """`--solver-seeds` (bench table1, caution): solve every dialog policy with solver seeds
    0..N-1 and report the spread over them (`experiments.spread`); 1 is the single solve."""
    extraction: tuple[str, ...] = ("kb",)
    """`--extraction` (bench navigation): how the shop-room1 model reaches the shop-room2
    learner, compared with none (always run): "kb" (through the knowledge base), "counts"."""
    wrong_serve_penalty: float | None = None
    """`--wrong-serve-penalty`: the dialog's charge for a wrong serve (None: the default 40)."""
    leg_stake: str = "delivery"
    """`--leg-stake`: legs planned for the delivery's stake (+-180 at 0.999) or the
    navigation task's (+-100 at 0.99)."""
    static: str = "outdated"
    """`--static` (bench table1): the static robot's dialog uses its br-0.3 model ("outdated")
    or ignores navigation ("nav-blind": T^D the identity, a plain +-80 dialog manager)."""
    dialog: DialogKind = DialogKind.FLAT
    """`--dialog`: the dialog manager of the dialog experiments (flat, the paper's POMDP, by
    default; scaled: the summary-space manager on the same model)."""
    krr_start: str = "outdated"
    """`--krr-start` (bench table1): KRR-RL starts from the static robot's br-0.3 knowledge
    and updates it ("outdated", the paper's setup) or learns each br from nothing ("scratch")."""


@dataclass(slots=True)
class BenchResult:
    """What an experiment found; `notes` are Markdown paragraphs printed under the table."""

    rows: list[dict[str, Any]]
    paper: list[dict[str, Any]] = field(default_factory=list)
    columns: Sequence[str] | None = None
    """Columns of the Markdown table, in order (default: the keys of the first row)."""
    notes: list[str] = field(default_factory=list)
    plots: list[Path] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)
    """Further JSON fields (e.g. curves) written beside rows."""


def _fmt(value: Any) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        if math.isnan(value):
            return "–"
        if value != 0 and abs(value) < 0.001:
            return f"{value:.2e}"
        return f"{value:.3f}"
    return str(value)


def markdown_table(rows: Iterable[Row], columns: Sequence[str] | None = None) -> str:
    """A GitHub Markdown table of flat rows."""
    rows = list(rows)
    if not rows:
        return "_(no rows)_"
    cols = list(columns) if columns else list(rows[0].keys())
    out = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    out += ["| " + " | ".join(_fmt(r.get(c, "")) for c in cols) + " |" for r in rows]
    return "\n".join(out)


def atomic_write_text(path: Path, text: str) -> None:
    """Write a UTF-8 text file atomically (see `reasoning.store.atomic_write`)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, text.encode("utf-8"))


def write_outputs(
    name: str, ctx: BenchContext, result: BenchResult, wall_s: float
) -> tuple[Path, Path, str]:
    """Write NAME.json and NAME.md into the output folder; return their paths and the Markdown."""
    doc: dict[str, Any] = {
        "experiment": name,
        "seed": ctx.settings.seed,
        "trials": ctx.trials,
        "wall_s": round(wall_s, 3),
        "rows": result.rows,
        "paper": result.paper,
    }
    doc.update(result.extra)
    header = f"seed {ctx.settings.seed}, {ctx.trials} trials, wall time {wall_s:.1f} s"
    if ctx.trap is not None:
        doc["trap"] = ctx.trap
        header += f", walkers trap {ctx.trap:g} of their blocks (--trap)"
    if ctx.solver_seeds > 1:
        doc["solver_seeds_n"] = ctx.solver_seeds
        header += f", {ctx.solver_seeds} solver seeds (--solver-seeds)"
    table = markdown_table(result.rows, result.columns)
    md = [f"## bench {name}", "", header, "", "### ours", "", table]
    if result.paper:
        md += ["", "### paper", "", markdown_table(result.paper)]
    for note in result.notes:
        md += ["", note]
    for plot in result.plots:
        md += ["", f"![{plot.stem}]({plot.name})"]
    text = "\n".join(md) + "\n"
    json_path = ctx.out_dir / f"{name}.json"
    md_path = ctx.out_dir / f"{name}.md"
    atomic_write_text(json_path, json.dumps(doc, indent=2, default=float) + "\n")
    atomic_write_text(md_path, text)
    return json_path, md_path, text


ProgressFn = Callable[[Iterable[Any], str, int | None], Iterable[Any]]


def progress(ctx: BenchContext, iterable: Iterable[Any], desc: str, total: int | None = None
             ) -> Iterable[Any]:
    """Wrap an iterable in a tqdm bar on stderr when the context wants progress."""
    if not ctx.progress:
        return iterable
    from tqdm import tqdm

    bar: Iterable[Any] = tqdm(iterable, desc=desc, total=total, leave=False, dynamic_ncols=True)
    return bar


def pyplot() -> Any:
    """Matplotlib's pyplot on the file-only Agg backend (experiments write PNGs, never windows)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(ctx: BenchContext, fig: Any, name: str, dpi: int = 110) -> Path:
    """Write a pyplot figure to `ctx.out_dir / name`, close it and return the path."""
    ctx.out_dir.mkdir(parents=True, exist_ok=True)
    path = ctx.out_dir / name
    fig.savefig(path, dpi=dpi)
    pyplot().close(fig)
    return path

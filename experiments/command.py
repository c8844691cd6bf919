"""`krr-assistant bench NAME`: run one of the paper's experiments and write its tables and plots."""

from __future__ import annotations

import argparse
import importlib
import json
import sys
import time
from pathlib import Path
from typing import Any

from assistant.settings import CommonSettings, DialogKind, add_common_options, add_dialog_option
from bus.errors import BadInputError
from experiments.common import BenchContext, write_outputs

#: Experiment name -> module (each defines NAME, SUMMARY, DEFAULT_TRIALS and run(ctx)).
EXPERIMENTS: dict[str, str] = {
    "table1": "experiments.table1",
    "table2": "experiments.table2",
    "cdf": "experiments.cdf",
    "trial": "experiments.trial",
    "caution": "experiments.caution",
    "adaptive": "experiments.adaptive",
    "navigation": "experiments.navigation",
}


TRAP_EXPERIMENTS = ("table1", "table2", "cdf", "trial", "caution")
"""The dialog experiments, whose office comes from `dialog_world.office_of`."""

SOLVER_SEED_EXPERIMENTS = ("table1", "caution")
"""The experiments that take `--solver-seeds`."""


def add_parser(sub: Any) -> None:
    """Register `bench` on the top-level sub-parsers."""
    listing = "\n".join(f"  {name}" for name in EXPERIMENTS) or "  (none yet)"
    p = sub.add_parser(
        "bench",
        help="run one of the paper's experiments (tables as JSON + Markdown, plots as PNG)",
        description="Run one of the paper's experiments. Writes DIR/NAME.json, DIR/NAME.md and "
        "DIR/NAME*.png, and prints the Markdown table with the paper's numbers beside ours.",
        epilog="experiments:\n" + listing,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("experiment", metavar="NAME", help="experiment name (see below)")
    p.add_argument("--trials", type=int, default=None, help="trials (default: per experiment)")
    p.add_argument(
        "--solver-seeds", type=int, metavar="N", default=1,
        help=f"{' and '.join(SOLVER_SEED_EXPERIMENTS)} only: solve every dialog policy with "
        "solver seeds 0..N-1 (the learning, requests and draws fixed) and print each cell's "
        "mean and standard deviation over them (default 1: the single solve)",
    )
    p.add_argument(
        "--out", metavar="DIR", default="out/bench", help="output folder (default: out/bench)"
    )
    p.add_argument(
        "--trap", type=float, metavar="SHARE", default=None,
        help="sensitivity run: walkers trap this share of the moves they block instead of the "
        f"map's [dynamics] trap (only {', '.join(TRAP_EXPERIMENTS)})",
    )
    p.add_argument(
        "--extraction", metavar="WAYS", default="kb",
        help="navigation only: how the shop-room1 model reaches shop-room2, compared with "
        "none: kb (through the knowledge base: pr-atoms, Procedure 2; the default), counts "
        "(R-Max counts copied), none (the baseline alone), or a comma list, e.g. kb,counts",
    )
    p.add_argument(
        "--krr-start", choices=("outdated", "scratch"), default="outdated",
        help="table1 only: KRR-RL starts from the static robot's br-0.3 knowledge and updates "
        "it by learning in the new world (outdated, the paper's setup; the default), or learns "
        "each br from nothing (scratch)",
    )
    p.add_argument(
        "--wrong-serve-penalty", type=float, metavar="X", default=None,
        help="dialog experiments: the dialog's charge for a wrong serve (default 40; 0 is the "
        "paper's literal reward)",
    )
    p.add_argument(
        "--leg-stake", choices=("delivery", "navigation"), default="delivery",
        help="dialog experiments: legs (and P^N, T^D) planned for the delivery's stake "
        "(+-180 at 0.999, the default) or the navigation task's (+-100 at 0.99)",
    )
    p.add_argument(
        "--static", choices=("outdated", "nav-blind"), default="outdated",
        help="table1 only: the static robot's dialog uses its br-0.3 model (outdated, the "
        "default) or ignores navigation (nav-blind: a plain +-80 dialog manager)",
    )
    add_dialog_option(
        p, default="flat",
        help="dialog experiments: the dialog manager, flat (the paper's POMDP; the default), "
        "scaled (the summary-space manager on the same model) or auto (by size)",
    )
    add_common_options(p)
    p.set_defaults(func=run)


EXTRACTIONS = ("kb", "counts", "none")


def parse_extraction(text: str) -> tuple[str, ...]:
    """`--extraction`'s ways, without none (the baseline is always run)."""
    ways = [w.strip() for w in text.split(",") if w.strip()]
    bad = [w for w in ways if w not in EXTRACTIONS]
    if bad or not ways:
        raise BadInputError(f"--extraction: {bad[0] if bad else 'nothing'!r} is not one of "
                            f"{', '.join(EXTRACTIONS)}")
    return tuple(dict.fromkeys(w for w in ways if w != "none"))


def check_solver_seeds(n: int, experiment: str) -> int:
    """`--solver-seeds`: at least 1, and above 1 only for `SOLVER_SEED_EXPERIMENTS`."""
    if n < 1:
        raise BadInputError(f"--solver-seeds must be at least 1, not {n}")
    if n > 1 and experiment not in SOLVER_SEED_EXPERIMENTS:
        raise BadInputError(f"--solver-seeds applies to {' and '.join(SOLVER_SEED_EXPERIMENTS)} "
                            f"only, not {experiment}")
    return n


def run(args: argparse.Namespace) -> int:
    """Run the named experiment and write its outputs."""
    if args.experiment not in EXPERIMENTS:
        known = ", ".join(EXPERIMENTS) or "none"
        raise BadInputError(f"unknown experiment {args.experiment!r} (known: {known})")
    module = importlib.import_module(EXPERIMENTS[args.experiment])
    trials = int(args.trials if args.trials is not None else module.DEFAULT_TRIALS)
    if trials < 1:
        raise BadInputError(f"--trials must be at least 1, not {trials}")
    if args.trap is not None:
        if args.experiment not in TRAP_EXPERIMENTS:
            raise BadInputError(f"--trap applies to {', '.join(TRAP_EXPERIMENTS)} only, "
                                f"not {args.experiment}")
        if not 0.0 <= args.trap <= 1.0:
            raise BadInputError(f"--trap must be a share in [0, 1], not {args.trap:g}")
    extraction = parse_extraction(args.extraction)
    solver_seeds = check_solver_seeds(args.solver_seeds, args.experiment)
    if args.extraction != "kb" and args.experiment != "navigation":
        raise BadInputError(f"--extraction applies to navigation only, not {args.experiment}")
    if (args.krr_start != "outdated" or args.static != "outdated") and (
            args.experiment != "table1"):
        raise BadInputError(f"--krr-start and --static apply to table1 only, not "
                            f"{args.experiment}")
    dialog_only = (args.wrong_serve_penalty is not None or args.leg_stake != "delivery")
    if dialog_only and args.experiment not in TRAP_EXPERIMENTS:
        raise BadInputError(f"--wrong-serve-penalty and --leg-stake apply to "
                            f"{', '.join(TRAP_EXPERIMENTS)} only, not {args.experiment}")
    if args.wrong_serve_penalty is not None and not (
            0.0 <= args.wrong_serve_penalty < float("inf")):
        raise BadInputError(f"--wrong-serve-penalty must be a finite number >= 0, not "
                            f"{args.wrong_serve_penalty:g}")
    dialog = DialogKind.from_arg(args.dialog)
    if dialog is not DialogKind.FLAT and args.experiment not in TRAP_EXPERIMENTS:
        raise BadInputError(f"--dialog applies to {', '.join(TRAP_EXPERIMENTS)} only, not "
                            f"{args.experiment}")
    settings = CommonSettings.from_args(args)
    ctx = BenchContext(
        settings=settings, trials=trials, out_dir=Path(args.out),
        progress=(not settings.json) and sys.stderr.isatty(), trap=args.trap,
        solver_seeds=solver_seeds,
        extraction=extraction, krr_start=args.krr_start,
        wrong_serve_penalty=args.wrong_serve_penalty, leg_stake=args.leg_stake,
        static=args.static, dialog=dialog,
    )
    start = time.perf_counter()
    result = module.run(ctx)
    wall = time.perf_counter() - start
    json_path, md_path, text = write_outputs(args.experiment, ctx, result, wall)
    if settings.json:
        print(json.dumps({"experiment": args.experiment, "json": str(json_path),
                          "markdown": str(md_path), "wall_s": round(wall, 3),
                          "rows": result.rows}, default=float))
    else:
        print(text)
        print(f"wrote {json_path}, {md_path}" + "".join(f", {p}" for p in result.plots))
    return 0

"""`krr-assistant learn`: idle-time R-Max learning (Procedure 1) on its own, updating the KB."""

from __future__ import annotations

import argparse
import json
import sys
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from assistant.seeds import Streams
from assistant.settings import CommonSettings, add_common_options
from bus.errors import BadInputError
from nav.rmax import RMaxConfig
from reasoning.kb import KnowledgeBase
from reasoning.learning import EpisodeLog, IdleLearner, LearnConfig, LearnReport, conditions_of
from reasoning.store import OUTCOMES, FactorKey, LearnedKnowledge
from sim_world.office_map import OfficeMap, load_map


def add_parser(sub: Any) -> None:
    """Register `learn` on the top-level sub-parsers."""
    p = sub.add_parser(
        "learn",
        help="idle-time R-Max learning of navigation, written back to the knowledge base",
        description="Practise navigation tasks (shop to each room and back, under each value of "
        "the map's factors) with R-Max in the grid simulator until they converge or a budget "
        "is spent (Ctrl-C stops early and still saves), then write the learned success rates "
        "into the state directory as P-log pr-atoms plus counts. Learning resumes from what is "
        "already there.",
    )
    p.add_argument("--episodes", type=int, default=60, metavar="N",
                   help="episode budget (default: %(default)s)")
    p.add_argument("--budget", type=int, default=None, metavar="STEPS",
                   help="step budget (default: none)")
    p.add_argument("--br", type=float, default=None, metavar="RATE",
                   help="blocking rate of every blocking area in the simulated world "
                   "(default: the map's)")
    p.add_argument("--factor", action="append", default=None, metavar="NAME=VALUE",
                   help="practise only under this factor value (repeatable, e.g. time=morning)")
    p.add_argument("--m-known", type=int, default=RMaxConfig().m_known, metavar="M",
                   help="R-Max's M: samples before a pair is known (default: %(default)s)")
    add_common_options(p)
    p.set_defaults(func=run)


@dataclass(frozen=True, slots=True)
class LearnSettings:
    """What `learn` is told, validated once from the command line."""

    common: CommonSettings
    """The options every command takes."""
    episodes: int
    """Episode budget of the session (at least 1)."""
    steps: int | None
    """Step budget (at least 1; None: no step budget)."""
    br: float | None
    """Blocking rate of every blocking area of the simulated world, in [0, 1] (None: the
    map's)."""
    factors: tuple[tuple[str, str], ...]
    """``--factor NAME=VALUE`` pairs: practise only under these values (empty: under all).
    Checked against the map's factors once the map is loaded (`_practised_values`)."""
    m_known: int
    """R-Max's M: samples before a (cell, move) pair is known (at least 1)."""

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> LearnSettings:
        """The settings of the parsed command line of `learn`.

        Raises:
            BadInputError: A value out of range or a malformed ``--factor`` (one line).
        """
        common = CommonSettings.from_args(args)
        if args.episodes < 1:
            raise BadInputError(f"--episodes must be at least 1, not {args.episodes}")
        if args.budget is not None and args.budget < 1:
            raise BadInputError(f"--budget must be at least 1, not {args.budget}")
        if args.m_known < 1:
            raise BadInputError(f"--m-known must be at least 1, not {args.m_known}")
        if args.br is not None and not 0.0 <= args.br <= 1.0:
            raise BadInputError(f"--br must be in [0, 1], not {args.br}")
        factors = []
        for spec in args.factor or ():
            name, sep, value = spec.partition("=")
            if not sep or not name or not value:
                raise BadInputError(f"--factor {spec!r}: expected NAME=VALUE")
            factors.append((name, value))
        return cls(common=common, episodes=int(args.episodes), steps=args.budget, br=args.br,
                   factors=tuple(factors), m_known=int(args.m_known))


def _practised_values(office: OfficeMap, chosen: Sequence[tuple[str, str]]
                      ) -> tuple[FactorKey, ...] | None:
    """The factor values to practise under, from ``--factor`` (None: all of the map's)."""
    if not chosen:
        return None
    wanted: dict[str, list[str]] = {}
    known = {f.name: f for f in office.factors}
    for name, value in chosen:
        if name not in known or value not in known[name].values:
            options = "; ".join(f"{f.name}={'|'.join(f.values)}" for f in office.factors)
            raise BadInputError(f"--factor {f'{name}={value}'!r}: expected NAME=VALUE with "
                                f"{options or '-'}")
        wanted.setdefault(name, []).append(value)
    return tuple(s for s in conditions_of(office)
                 if all(dict(s)[k] in v for k, v in wanted.items()))


def summary_rows(learned: LearnedKnowledge) -> list[dict[str, Any]]:
    """Per area and factor values: samples, share of each outcome (known contexts only)."""
    rows = []
    for (area, factors), counts in learned.pooled(known_only=True).items():
        total = sum(counts)
        row: dict[str, Any] = {
            "area": area,
            "factors": dict(factors),
            "samples": total,
            "success": round(counts[0] / total, 4),
        }
        row.update({o: round(c / total, 4) for o, c in zip(OUTCOMES[1:], counts[1:],
                                                            strict=True)})
        rows.append(row)
    return rows


def _print_summary(report: LearnReport, settings: CommonSettings, office: OfficeMap) -> None:
    ok = sum(e.success for e in report.episodes)
    print(f"learned knowledge version {report.version} of map {office.name} in "
          f"{settings.state_dir}")
    print(f"{len(report.episodes)} episodes ({ok} reached the goal), {report.steps} steps, "
          f"ended: {report.ended}")
    rows = summary_rows(report.learned)
    if not rows:
        print("nothing is known yet (every context has fewer than "
              f"{report.learned.known_threshold} samples)")
        return
    print(f"{'area':<10} {'factors':<16} {'samples':>8} {'success':>8} {'trapped':>8}")
    for r in rows:
        factors = ",".join(f"{k}={v}" for k, v in r["factors"].items()) or "-"
        print(f"{r['area']:<10} {factors:<16} {r['samples']:>8} {r['success']:>8.3f} "
              f"{r['trapped']:>8.3f}")


def run(args: argparse.Namespace) -> int:
    """Run one learning session and print what was learned."""
    settings = LearnSettings.from_args(args)
    common = settings.common
    office = load_map(common.map_path)
    if settings.br is not None:
        office = office.with_blocking_rate(settings.br)
    kb = KnowledgeBase.load(office, common.kb_paths, common.state_dir)
    config = LearnConfig(episodes=settings.episodes, steps=settings.steps,
                         rmax=RMaxConfig(m_known=settings.m_known),
                         conditions=_practised_values(office, settings.factors))
    learner = IdleLearner(kb, Streams.from_seed(common.seed).learner, config)
    stop = threading.Event()
    bar = None
    if not common.json and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=settings.episodes, desc="learning", unit="episode", leave=False,
                   dynamic_ncols=True)

    def tick(log: EpisodeLog) -> None:
        if bar is not None:
            bar.update(1)
            bar.set_postfix_str(f"{log.task} {'ok' if log.success else 'fail'}")

    result: list[LearnReport] = []
    failure: list[BaseException] = []

    def work() -> None:
        try:
            result.append(learner.run(stop, tick))
        except BaseException as exc:  # handed to the main thread
            failure.append(exc)

    worker = threading.Thread(target=work, name="idle-learner", daemon=True)
    worker.start()
    try:
        while worker.is_alive():
            worker.join(timeout=0.2)
    except KeyboardInterrupt:
        stop.set()  # the learner truncates its episode and still writes back
        worker.join()
    finally:
        if bar is not None:
            bar.close()
    if failure:
        raise failure[0]
    report = result[0]
    if common.json:
        print(json.dumps({
            "command": "learn", "map": office.name, "state_dir": str(common.state_dir),
            "version": report.version, "episodes": len(report.episodes),
            "successes": sum(e.success for e in report.episodes), "steps": report.steps,
            "ended": report.ended, "known_threshold": report.learned.known_threshold,
            "areas": summary_rows(report.learned),
        }))
    else:
        _print_summary(report, common, office)
    return 0

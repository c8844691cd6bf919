"""The one module that touches plingo and clingo: P-log queries and plain fact extraction.

plingo 1.1.0 has no library API: its `PlingoApp` prints probabilities and creates a temporary
directory in its constructor that it never removes. We therefore drive plingo's own building
blocks in-process, exactly as `PlingoApp.main` does for `--frontend=plog` (the P-log
transformer, the P-log meta encoding, enumeration of every possible world with its weak-constraint
cost, plingo's `ProbabilityModule` for the normalised world probabilities), but collect the query
probabilities as data instead of printing them, and never instantiate `PlingoApp`, so no
temporary directory is created at all. Each call runs in its own private temporary directory
(where the program text is written for clingo's parser), removed when the call ends.

Answers are cached by (program text, queries): plingo enumerates every world, so the same
question asked twice costs nothing the second time. Syntax errors and programs without any
possible world raise `bus.errors.KnowledgeError` with one line naming the origin.
"""

from __future__ import annotations

import shutil
import tempfile
import threading
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any, cast

import clingo
from clingo.application import Flag
from clingo.ast import AST, ProgramBuilder, parse_files
from clingo.script import enable_python
from plingo.opt import MinObs
from plingo.plingo_app import THEORY
from plingo.plog import get_meta_encoding
from plingo.probability import ProbabilityModule
from plingo.query import check_model_for_query, collect_query
from plingo.transformer import PlingoTransformer

from bus.errors import KnowledgeError

#: plingo's default precision of the integer weights (log-probabilities times 10**5).
POWER_OF_TEN = 5

_LOCK = threading.Lock()
_CACHE: dict[tuple[str, tuple[str, ...]], QueryAnswer] = {}
_CACHE_LIMIT = 512


@dataclass(frozen=True, slots=True)
class QueryAnswer:
    """The answer of one P-log query call."""

    probabilities: Mapping[str, float]
    """Query atom (clingo's canonical text, e.g. ``req(coke,room2,bob)``) -> probability."""
    worlds: int
    """How many possible worlds plingo enumerated (the cost of the call)."""


class _Messages:
    """Collects clingo's warnings and errors so they become one-line KnowledgeErrors."""

    def __init__(self, path: Path | None = None, origin: str = "") -> None:
        self.lines: list[str] = []
        self.path = str(path) if path is not None else None
        self.origin = origin

    def __call__(self, code: Any, message: str) -> None:
        if self.path:
            message = message.replace(self.path, self.origin)
        text = " ".join(message.split())
        if "info:" not in text:
            self.lines.append(text)


def canonical(atom: str) -> str:
    """The canonical clingo text of a ground atom (``req( coke ,room1, bob)`` -> ``req(coke,...``).

    Raises:
        KnowledgeError: the text is not a ground term.
    """
    try:
        return str(clingo.parse_term(atom))
    except RuntimeError as exc:
        raise KnowledgeError(f"query atom {atom!r} is not a ground term") from exc


def _first_problem(messages: _Messages, origin: str, exc: BaseException) -> KnowledgeError:
    detail = next((m for m in messages.lines if "error" in m), None) or str(exc).strip()
    detail = detail.splitlines()[0] if detail else type(exc).__name__
    if not detail.startswith(origin):
        detail = f"{origin}: {detail}"
    return KnowledgeError(f"P-log program rejected: {detail}")


def query(program: str, queries: Iterable[str] = (), origin: str = "<knowledge base>"
          ) -> QueryAnswer:
    """Probabilities of query atoms under the P-log program (plingo's plog front end).

    Query atoms come from the `queries` argument and from ``&query(...)`` rules in the program
    (non-ground ones are grounded, e.g. ``&query(req(I,R,P)) :- item(I), room(R), person(P).``).

    Args:
        program: P-log program text in plingo's syntax (`&random`, `&pr`, `&obs`, `&do`).
        queries: ground atoms to ask for.
        origin: a name for error messages (a file name, or what the program is for).

    Returns:
        The probability of every query atom and the number of worlds enumerated.

    Raises:
        KnowledgeError: bad syntax, or no possible world (inconsistent evidence).
    """
    wanted = tuple(canonical(q) for q in queries)
    key = (program, wanted)
    with _LOCK:
        cached = _CACHE.get(key)
    if cached is not None:
        return cached
    answer = _solve(program, wanted, origin)
    with _LOCK:
        if len(_CACHE) >= _CACHE_LIMIT:
            _CACHE.clear()
        _CACHE[key] = answer
    return answer


def cache_clear() -> None:
    """Forget every cached answer (benchmarks use it to time cold calls)."""
    with _LOCK:
        _CACHE.clear()


def _solve(program: str, wanted: tuple[str, ...], origin: str) -> QueryAnswer:
    workdir = Path(tempfile.mkdtemp(prefix="krr-plingo-"))
    path = workdir / "program.lp"
    messages = _Messages(path, origin)
    ctl = clingo.Control(["--warn=none"], logger=messages, message_limit=5)
    try:
        text = program + "\n" + "".join(f"&query({q}).\n" for q in wanted)
        path.write_text(text, encoding="utf-8")
        enable_python()  # plingo's P-log meta encoding computes log-weights in a #script
        ctl.add("base", [], THEORY)
        ctl.add("base", [], get_meta_encoding())
        ctl.add("base", [], f"#const _plingo_factor={POWER_OF_TEN}.")
        transformer = PlingoTransformer(["plog", Flag(False), Flag(False), POWER_OF_TEN])
        with ProgramBuilder(ctl) as builder:
            parse_files(
                [str(path)],
                lambda stm: builder.add(cast(AST, transformer.visit(stm, builder=builder))),
                logger=messages, message_limit=5,
            )
        observer = MinObs(False)
        ctl.register_observer(observer)
        ctl.ground([("base", [])])
        found = collect_query(ctl.theory_atoms, None)
        ctl.configuration.solve.opt_mode = f"enum,{2**63 - 1},{2**63 - 1}"  # type: ignore[union-attr]
        ctl.configuration.solve.models = 0  # type: ignore[union-attr]
        costs: list[list[int]] = []
        with ctl.solve(yield_=True) as handle:  # type: ignore[union-attr]
            for model in handle:
                costs.append(list(model.cost))
                found = check_model_for_query(found, model)
    except (RuntimeError, ValueError, AttributeError, SyntaxError) as exc:
        raise _first_problem(messages, origin, exc) from None
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
    if not costs:
        raise KnowledgeError(f"{origin}: no possible world (the evidence is inconsistent)")
    if not observer.priorities:
        probs = [1.0 / len(costs)] * len(costs)  # no random attribute: worlds are equally likely
    else:
        module = ProbabilityModule(costs, observer.priorities,
                                   ["plog", Flag(False), POWER_OF_TEN])  # type: ignore[list-item]
        probs = list(module.model_probs)
    result = {str(sym): float(sum(probs[i] for i in idx)) for sym, idx in found}
    for q in wanted:
        result.setdefault(q, 0.0)
    return QueryAnswer(MappingProxyType(result), len(costs))


def facts(program: str, predicates: Sequence[tuple[str, int]], origin: str = "<knowledge base>"
          ) -> dict[tuple[str, int], list[tuple[str, ...]]]:
    """The ground atoms of some predicates in the unique answer of a plain (non-P-log) program.

    Used to read the sorts (`item/1`, `person/1`, `room/1`, `office/2`, ...) out of the knowledge
    files; P-log theory atoms are skipped, so the same files can be passed.

    Raises:
        KnowledgeError: bad syntax, or the plain part has no answer.
    """
    workdir = Path(tempfile.mkdtemp(prefix="krr-clingo-"))
    path = workdir / "program.lp"
    messages = _Messages(path, origin)
    ctl = clingo.Control(["--warn=none", "--models=1"], logger=messages, message_limit=5)
    found: dict[tuple[str, int], list[tuple[str, ...]]] = {p: [] for p in predicates}
    try:
        path.write_text(program, encoding="utf-8")
        with ProgramBuilder(ctl) as builder:
            def keep(stm: AST) -> None:
                if "&" not in str(stm):  # drop P-log theory rules; keep rigid knowledge
                    builder.add(stm)
            parse_files([str(path)], keep, logger=messages, message_limit=5)
        ctl.ground([("base", [])])
        answered = False
        with ctl.solve(yield_=True) as handle:  # type: ignore[union-attr]
            for model in handle:
                answered = True
                for sym in model.symbols(atoms=True):
                    sig = (sym.name, len(sym.arguments))
                    if sig in found:
                        found[sig].append(tuple(str(a) for a in sym.arguments))
                break
    except (RuntimeError, ValueError) as exc:
        raise _first_problem(messages, origin, exc) from None
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
    if not answered:
        raise KnowledgeError(f"{origin}: the rigid knowledge is inconsistent (no answer set)")
    for sig in found:
        found[sig].sort()
    return found


def check_syntax(program: str, origin: str) -> None:
    """Parse a P-log program without solving it.

    Raises:
        KnowledgeError: the program does not parse (message names `origin`).
    """
    messages = _Messages(Path("<string>"), origin)
    try:
        clingo.ast.parse_string(program, lambda stm: None, logger=messages, message_limit=5)
    except RuntimeError as exc:
        raise _first_problem(messages, origin, exc) from None

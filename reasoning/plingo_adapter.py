"""The one module that touches plingo and clingo: P-log queries and plain fact extraction.

plingo 1.1.0 has no library API: its `PlingoApp` prints probabilities and creates a temporary
directory in its constructor that it never removes. We therefore drive plingo's own building
blocks in-process, exactly as `PlingoApp.main` does for `--frontend=plog` (the P-log
transformer, the P-log meta encoding, enumeration of every possible world with its weak-constraint
cost, plingo's `ProbabilityModule` for the normalised world probabilities), but collect the query
probabilities as data instead of printing them. We never instantiate `PlingoApp` and parse
programs from strings, so no temporary file or directory is created at all (a test checks).

Answers are cached by (program text, queries): plingo enumerates every world, so the same
question asked twice costs nothing the second time. A program may come in parts; plingo's
P-log translation of each part is cached by its text, so the unchanging knowledge is parsed and
translated once while evidence varies. Syntax errors and programs without any
possible world raise `bus.errors.KnowledgeError` with one line naming the origin.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any, cast

import clingo
from clingo.application import Flag
from clingo.ast import AST, ProgramBuilder, parse_string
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
_CACHE: dict[tuple[tuple[str, ...], bool], QueryAnswer] = {}
_AST: dict[str, tuple[AST, ...]] = {}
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


Program = str | Sequence[str]


def query(program: Program, queries: Iterable[str] = (), origin: str = "<knowledge base>",
          marginals: Sequence[tuple[str, int]] = ()) -> QueryAnswer:
    """Probabilities of query atoms under the P-log program (plingo's plog front end).

    Query atoms come from the `queries` argument and from ``&query(...)`` rules in the program
    (non-ground ones are grounded, e.g. ``&query(req(I,R,P)) :- item(I), room(R), person(P).``).
    `marginals` asks for every atom of some predicates at once (``[("req", 3)]``), read from the
    shown atoms of each world: much cheaper than hundreds of query atoms.

    Args:
        program: P-log program text in plingo's syntax (`&random`, `&pr`, `&obs`, `&do`), or a
            sequence of parts; each part's translation by plingo's P-log transformer is cached,
            so a large unchanging part (the knowledge) is parsed once, whatever the evidence.
        queries: ground atoms to ask for.
        origin: a name for error messages (a file name, or what the program is for).
        marginals: (name, arity) of predicates whose every atom's probability is wanted.

    Returns:
        The probability of every query atom (and of every atom of `marginals` true in some
        world) and the number of worlds enumerated.

    Raises:
        KnowledgeError: bad syntax, or no possible world (inconsistent evidence).
    """
    parts = (program,) if isinstance(program, str) else tuple(program)
    wanted = tuple(canonical(q) for q in queries)
    tail = "".join(f"&query({q}).\n" for q in wanted)
    tail += "".join(f"#show {name}/{arity}.\n" for name, arity in marginals)
    parts = (*parts, tail)
    key = (parts, bool(marginals))
    with _LOCK:
        cached = _CACHE.get(key)
    if cached is not None:
        return cached
    answer = _solve(parts, wanted, origin, bool(marginals))
    with _LOCK:
        if len(_CACHE) >= _CACHE_LIMIT:
            _CACHE.clear()
        _CACHE[key] = answer
    return answer


def cache_clear(translations: bool = True) -> None:
    """Forget every cached answer (and translation): benchmarks use it to time cold calls."""
    with _LOCK:
        _CACHE.clear()
        if translations:
            _AST.clear()


class _Collect:
    """A stand-in for clingo's ProgramBuilder that keeps the translated statements."""

    def __init__(self) -> None:
        self.statements: list[AST] = []

    def add(self, statement: AST) -> None:
        self.statements.append(statement)


def _translate(text: str, origin: str) -> tuple[AST, ...]:
    """Parse one part and translate it with plingo's P-log transformer (cached by text)."""
    with _LOCK:
        cached = _AST.get(text)
    if cached is not None:
        return cached
    messages = _Messages(Path("<string>"), origin)
    transformer = PlingoTransformer(["plog", Flag(False), Flag(False), POWER_OF_TEN])
    out = _Collect()
    try:
        parse_string(text, lambda stm: out.add(cast(AST, transformer.visit(stm, builder=out))),
                     logger=messages, message_limit=5)
    except (RuntimeError, ValueError, AttributeError, SyntaxError) as exc:
        raise _first_problem(messages, origin, exc) from None
    result = tuple(out.statements)
    with _LOCK:
        if len(_AST) >= _CACHE_LIMIT:
            _AST.clear()
        _AST[text] = result
    return result


def _solve(parts: tuple[str, ...], wanted: tuple[str, ...], origin: str, show: bool
           ) -> QueryAnswer:
    statements = [stm for part in parts for stm in _translate(part, origin)]
    messages = _Messages(Path("<string>"), origin)
    ctl = clingo.Control(["--warn=none"], logger=messages, message_limit=5)
    try:
        enable_python()  # plingo's P-log meta encoding computes log-weights in a #script
        ctl.add("base", [], THEORY)
        ctl.add("base", [], get_meta_encoding())
        ctl.add("base", [], f"#const _plingo_factor={POWER_OF_TEN}.")
        with ProgramBuilder(ctl) as builder:
            for stm in statements:
                builder.add(stm)
        observer = MinObs(False)
        ctl.register_observer(observer)
        ctl.ground([("base", [])])
        found = collect_query(ctl.theory_atoms, None)
        ctl.configuration.solve.opt_mode = f"enum,{2**63 - 1},{2**63 - 1}"  # type: ignore[union-attr]
        ctl.configuration.solve.models = 0  # type: ignore[union-attr]
        costs: list[list[int]] = []
        shown: list[list[str]] = []
        with ctl.solve(yield_=True) as handle:
            for model in handle:
                costs.append(list(model.cost))
                if found:
                    found = check_model_for_query(found, model)
                if show:
                    shown.append([str(sym) for sym in model.symbols(shown=True)])
    except (RuntimeError, ValueError, AttributeError, SyntaxError) as exc:
        raise _first_problem(messages, origin, exc) from None
    if not costs:
        raise KnowledgeError(f"{origin}: no possible world (the evidence is inconsistent)")
    if not observer.priorities:
        probs = [1.0 / len(costs)] * len(costs)  # no random attribute: worlds are equally likely
    else:
        module = ProbabilityModule(costs, observer.priorities,
                                   ["plog", Flag(False), POWER_OF_TEN])
        probs = list(module.model_probs)
    result = {str(sym): float(sum(probs[i] for i in idx)) for sym, idx in found}
    for i, atoms in enumerate(shown):
        for atom in atoms:
            result[atom] = result.get(atom, 0.0) + probs[i]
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
    messages = _Messages(Path("<string>"), origin)
    ctl = clingo.Control(["--warn=none", "--models=1"], logger=messages, message_limit=5)
    found: dict[tuple[str, int], list[tuple[str, ...]]] = {p: [] for p in predicates}
    try:
        with ProgramBuilder(ctl) as builder:
            def keep(stm: AST) -> None:
                if "&" not in str(stm):  # drop P-log theory rules; keep rigid knowledge
                    builder.add(stm)
            parse_string(program, keep, logger=messages, message_limit=5)
        ctl.ground([("base", [])])
        answered = False
        with ctl.solve(yield_=True) as handle:
            for model in handle:
                answered = True
                for sym in model.symbols(atoms=True):
                    sig = (sym.name, len(sym.arguments))
                    if sig in found:
                        found[sig].append(tuple(str(a) for a in sym.arguments))
                break
    except (RuntimeError, ValueError) as exc:
        raise _first_problem(messages, origin, exc) from None
    if not answered:
        raise KnowledgeError(f"{origin}: the rigid knowledge is inconsistent (no answer set)")
    for sig in found:
        found[sig].sort()
    return found


def _parse(program: str, origin: str, visit: Callable[[AST], None]) -> None:
    """Parse a program, handing each statement to `visit`.

    Raises:
        KnowledgeError: the program does not parse (message names `origin`).
    """
    messages = _Messages(Path("<string>"), origin)
    try:
        parse_string(program, visit, logger=messages, message_limit=5)
    except RuntimeError as exc:
        raise _first_problem(messages, origin, exc) from None


def check_syntax(program: str, origin: str) -> None:
    """Parse a P-log program without solving it.

    Raises:
        KnowledgeError: the program does not parse (message names `origin`).
    """
    _parse(program, origin, lambda stm: None)


def declared_facts(program: str, name: str, arity: int, origin: str
                   ) -> list[tuple[tuple[str, ...], int]]:
    """Every ground fact ``name(...)`` written in a program, as (arguments, line), pools expanded.

    Unlike `facts`, which reads the answer (where a fact written twice is one atom), this reads
    the text, so a person declared twice in a file can be named with both lines. Rules and
    facts with variables are not counted.

    Raises:
        KnowledgeError: the program does not parse (message names `origin`).
    """
    out: list[tuple[tuple[str, ...], int]] = []

    def visit(stm: AST) -> None:
        if stm.ast_type != clingo.ast.ASTType.Rule or stm.body:
            return
        for rule in stm.unpool():
            head = rule.head
            if head.ast_type != clingo.ast.ASTType.Literal or head.sign != 0:
                continue
            atom = head.atom
            if atom.ast_type != clingo.ast.ASTType.SymbolicAtom:
                continue
            term = atom.symbol
            if (term.ast_type != clingo.ast.ASTType.Function or term.name != name
                    or len(term.arguments) != arity):
                continue
            args = term.arguments
            if all(a.ast_type == clingo.ast.ASTType.SymbolicTerm for a in args):
                out.append((tuple(str(a.symbol) for a in args), int(rule.location.begin.line)))

    _parse(program, origin, visit)
    return out

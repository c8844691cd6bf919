"""The knowledge base: human knowledge (P-log files), learned pr-atoms, and the queries on them.

Every probability here comes from plingo through `reasoning.plingo_adapter`. Each query program
holds only what the question needs (plingo enumerates every possible world): the request prior
uses the sorts and the request attributes, a factor distribution one factor, the navigation
model the factors, the (area, move) device and the learned pr-atoms.
"""

from __future__ import annotations

import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bus.errors import BadInputError, KnowledgeError
from nav.mdp import GridMDP
from reasoning import plingo_adapter
from reasoning.construction import (
    NavigationTable,
    build_navigation_mdp,
    default_horizon,
    delivery_matrix,
    navigation_success,
    navigation_table,
)
from reasoning.facts import (
    map_facts,
    owner_share_facts,
    program_text,
    rules_out,
    without_lines,
)
from reasoning.requests import Request, all_requests
from reasoning.store import MOVES, OUTCOMES, KnowledgeStore
from reasoning.types import FactorEvidence, LearnedKnowledge
from reasoning.vocabulary import read_vocabulary
from sim_world.map_model import SHOP
from sim_world.office_map import OPEN, OfficeMap

#: The bundled human-knowledge programs, in the order they are combined.
PROGRAMS: tuple[str, ...] = ("sorts.lp", "request.lp", "factors.lp", "navigation.lp")


@dataclass(frozen=True, slots=True)
class OutcomeModel:
    """Procedure 2's reasoned outcome distributions for one state of knowledge about factors.

    ``probs[a, m, o]`` is P(outcome o | a move m from a cell in area `areas[a]`, evidence),
    with moves in `moves` order and outcomes in `store.OUTCOMES` order; rows sum to 1.
    """

    areas: tuple[str, ...]
    moves: tuple[str, ...]
    probs: np.ndarray
    evidence: tuple[tuple[str, tuple[str, ...]], ...]
    factor_probs: Mapping[str, Mapping[str, float]]
    """P(factor value | evidence) for each factor, as reasoned by plingo."""
    plingo_calls: int
    worlds: int


class KnowledgeBase:
    """Human knowledge plus learned knowledge about one office, answering queries with plingo."""

    def __init__(self, office: OfficeMap, user: Sequence[tuple[str, str]],
                 store: KnowledgeStore | None) -> None:
        self.office = office
        self._user = tuple(user)
        self._store = store
        self._lock = threading.Lock()
        self._tables: dict[object, NavigationTable] = {}
        self._busy: frozenset[tuple[str, str]] | None = None
        self._map_facts = map_facts(office)
        rigid = program_text("sorts.lp") + "".join(text for _, text in self._user)
        self._rigid = rigid + self._map_facts
        # the request sorts, and who works where (person -> room)
        self.vocabulary, self.offices = read_vocabulary(self._rigid, self._user, office)
        self._rigid += owner_share_facts(self.offices)
        self._learned, self._learned_lp = (store.load() if store is not None
                                           else (LearnedKnowledge(office.name), ""))
        self.version = self._learned.version

    @classmethod
    def load(cls, office: OfficeMap, kb_paths: Sequence[Path] = (),
             state_dir: Path | None = None) -> KnowledgeBase:
        """The default knowledge base plus `kb_paths`, with learned knowledge from `state_dir`.

        Raises:
            KnowledgeError: a file is unreadable, does not parse, or contradicts the map.
        """
        user: list[tuple[str, str]] = []
        for path in kb_paths:
            try:
                text = Path(path).read_text(encoding="utf-8")
            except (OSError, UnicodeDecodeError) as exc:
                reason = getattr(exc, "strerror", None) or str(exc)
                raise KnowledgeError(f"{path}: cannot read knowledge file ({reason})") from None
            plingo_adapter.check_syntax(text, origin=str(path))
            user.append((str(path), text))
        store = KnowledgeStore(state_dir, office.name) if state_dir is not None else None
        return cls(office, user, store)

    # -- vocabulary and requests ---------------------------------------------------------

    def busy(self) -> frozenset[tuple[str, str]]:
        """Human knowledge of busy areas: (area, factor value) pairs, no probabilities."""
        if self._busy is None:
            found = plingo_adapter.facts(self._rigid + program_text("navigation.lp"),
                                         [("busy", 2)], origin="navigation knowledge")
            self._busy = frozenset((a, v) for a, v in found[("busy", 2)])
        return self._busy

    def requests(self) -> list[Request]:
        """Every request, item-major then room then person (fixed order)."""
        v = self.vocabulary
        return all_requests(v.items, v.rooms, v.persons)

    def request_program(self) -> str:
        """The P-log program of the request prior (sorts + request attributes + user files)."""
        return self._rigid + program_text("request.lp")

    def request_prior(self) -> np.ndarray:
        """P over `requests()`, from plingo: the joint prior (marginals may look uniform)."""
        reqs = self.requests()
        answer = plingo_adapter.query(self.request_program(), origin="request prior",
                                      marginals=[("req", 3)])
        prior = np.array([answer.probabilities.get(r.atom(), 0.0) for r in reqs])
        return np.asarray(prior / prior.sum())  # remove plingo's 1e-5 weight rounding

    def request_prior_factored(self) -> np.ndarray:
        """`request_prior` from two small plingo queries where that is exact, [n].

        plingo enumerates every possible world, |items|·|rooms|·|persons| of them for the joint
        (7,500 in a building). When no user file mentions ``curr_item`` or ``req``, the item is
        a random attribute that no rule or pr-atom ties to anything, so in P-log's semantics
        ``P(I, R, P) = P(I) P(R, P)`` exactly: one query over the items and one over the
        (room, person) pairs (|items| + |rooms|·|persons| worlds). Otherwise this is the joint
        query of `request_prior`.
        """
        user = "".join(text for _, text in self._user)
        if "curr_item" in user or "req(" in user:
            return self.request_prior()
        v = self.vocabulary
        item_lp = "&random { curr_item(I) : item(I) }.\n"
        pair_lp = (without_lines(program_text("request.lp"), ("curr_item", "req("))
                   + "rp(R, P) :- curr_room(R), curr_person(P).\n")
        items = plingo_adapter.query(self._rigid + item_lp, origin="request prior (items)",
                                     marginals=[("curr_item", 1)]).probabilities
        pairs = plingo_adapter.query(self._rigid + pair_lp, origin="request prior (pairs)",
                                     marginals=[("rp", 2)]).probabilities
        pi = np.array([items.get(f"curr_item({i})", 0.0) for i in v.items])
        prp = np.array([[pairs.get(f"rp({r},{p})", 0.0) for p in v.persons] for r in v.rooms])
        prior = (pi[:, None, None] * prp[None, :, :]).reshape(-1)  # item-major, as requests()
        return np.asarray(prior / prior.sum())

    # -- exogenous factors ---------------------------------------------------------------

    def _check_evidence(self, factors: FactorEvidence | None) -> dict[str, tuple[str, ...]]:
        known = {f.name: f for f in self.office.factors}
        out: dict[str, tuple[str, ...]] = {}
        for name, values in (factors or {}).items():
            if name not in known:
                raise BadInputError(f"unknown factor {name!r} (map {self.office.name} has: "
                                    f"{', '.join(known) or 'none'})")
            vals = (values,) if isinstance(values, str) else tuple(values)
            bad = [v for v in vals if v not in known[name].values]
            if bad or not vals:
                raise BadInputError(f"factor {name}: {bad[0] if bad else 'no value'!r} is not "
                                    f"one of {', '.join(known[name].values)}")
            out[name] = tuple(dict.fromkeys(vals))
        return out

    def _evidence_text(self, evidence: Mapping[str, tuple[str, ...]]) -> str:
        known = {f.name: f for f in self.office.factors}
        lines = []
        for name, vals in evidence.items():
            lines += [f"&obs {{ curr_factor({name},{v}) }} = false."
                      for v in known[name].values if v not in vals]
        return "\n".join(lines) + "\n"

    def factor_program(self, factors: Sequence[str], evidence: Mapping[str, tuple[str, ...]]
                       ) -> str:
        """Sorts, map facts restricted to `factors`, their random attributes and evidence."""
        return "".join(self._factor_parts(factors, evidence))

    def _factor_parts(self, factors: Sequence[str], evidence: Mapping[str, tuple[str, ...]]
                      ) -> tuple[str, str]:
        others = [f"factor({f.name})." for f in self.office.factors if f.name not in factors]
        return (without_lines(self._rigid, others) + program_text("factors.lp"),
                self._evidence_text({k: v for k, v in evidence.items() if k in factors}))

    def factor_distribution(self, factor: str, evidence: Sequence[str] | None = None
                            ) -> dict[str, float]:
        """P(factor = value | the value is one of `evidence`), e.g. evidence ("morning", "noon").

        Raises:
            BadInputError: unknown factor or value.
        """
        values = next((f.values for f in self.office.factors if f.name == factor), ())
        ev = self._check_evidence({factor: tuple(evidence) if evidence else values})
        atoms = [f"curr_factor({factor},{v})" for v in values]
        answer = plingo_adapter.query(self._factor_parts([factor], ev), atoms,
                                      origin=f"factor {factor}")
        probs = np.array([answer.probabilities[a] for a in atoms])
        probs = probs / probs.sum()
        return {v: float(p) for v, p in zip(values, probs, strict=True)}

    # -- learned knowledge and Procedure 2 -----------------------------------------------

    def learned(self) -> LearnedKnowledge:
        """The learned counts and rates currently in effect."""
        with self._lock:
            return self._learned

    def learned_program(self) -> str:
        """The generated pr-atoms currently in effect."""
        with self._lock:
            return self._learned_lp

    def navigation_parts(self, evidence: Mapping[str, tuple[str, ...]]) -> tuple[str, str, str]:
        """The navigation program in three parts: knowledge, learned pr-atoms, evidence.

        Factors that affect no area are left out (they cannot change any answer), and so are the
        pr-atoms of contexts the evidence rules out (they could never apply).
        """
        relevant = [f.name for f in self.office.factors if f.affects]
        knowledge, ev = self._factor_parts(relevant, evidence)
        excluded = [f"{v}," for f in self.office.factors for v in f.values
                    if f.name in evidence and v not in evidence[f.name]]
        learned = self.learned_program()
        if excluded:
            learned = "".join(ln + "\n" for ln in learned.splitlines()
                              if not rules_out(ln, excluded))
        return knowledge + program_text("navigation.lp"), learned, ev

    def navigation_program(self, evidence: Mapping[str, tuple[str, ...]]) -> str:
        """One program answering every (area, move) outcome distribution under the evidence."""
        return "".join(self.navigation_parts(evidence))

    def context_table(self) -> tuple[dict[tuple[str, str, str], np.ndarray], int]:
        """P(outcome | area, move, factor values) for every context, reasoned by plingo.

        One plingo call on the navigation program without evidence (the factors and the
        (area, move) device are random attributes, so every context has positive probability):
        P(o | ctx) = P(next_ctx(A, M, K, o)) / P(ctx(A, M, K)). Cached with the program text, so
        it is recomputed only when the learned knowledge changes. Contexts never learned get
        P-log's default (uniform over outcomes). Returns the table and the worlds enumerated.
        """
        answer = plingo_adapter.query(self.navigation_parts({}), origin="navigation model",
                                      marginals=[("next_ctx", 4), ("ctx", 3)])
        got = answer.probabilities
        table: dict[tuple[str, str, str], np.ndarray] = {}
        for atom, p_ctx in got.items():
            if atom.startswith("ctx(") and p_ctx > 0:
                a, m, k = atom[4:-1].split(",")
                joint = np.array([got.get(f"next_ctx({a},{m},{k},{o})", 0.0) for o in OUTCOMES])
                table[(a, m, k)] = joint / joint.sum()
        return table, answer.worlds

    def key_distribution(self, evidence: Mapping[str, tuple[str, ...]]
                         ) -> tuple[dict[str, dict[str, float]], dict[str, dict[str, float]]]:
        """P(values of the factors affecting each area | evidence), and P(each factor's value).

        One small plingo call (the factors and the evidence only).
        """
        relevant = [f for f in self.office.factors if f.affects]
        answer = plingo_adapter.query(self._factor_parts([f.name for f in relevant], evidence),
                                      origin="factor evidence",
                                      marginals=[("area_key", 2), ("curr_factor", 2)])
        got = answer.probabilities
        keys: dict[str, dict[str, float]] = {}
        for atom, p in got.items():
            if atom.startswith("area_key(") and p > 0:
                area, key = atom[9:-1].split(",")
                keys.setdefault(area, {})[key] = p
        values = {f.name: {v: got.get(f"curr_factor({f.name},{v})", 0.0) for v in f.values}
                  for f in relevant}
        return keys, values

    def outcome_model(self, factors: FactorEvidence | None = None) -> OutcomeModel:
        """Procedure 2, reasoning step: P(outcome | area, move, evidence on factors).

        P(o | a, m, E) = sum_k P(k | E) P(o | a, m, k), where k ranges over the values of the
        factors affecting area a: both factors come from plingo (`key_distribution`, a small
        program of the factors and the evidence; `context_table`, the learned pr-atoms). This is
        the P-log model's own answer (its factors are independent of the area and move asked
        about; `outcome_model_single_program` asks plingo for it in one program and tests check
        they agree), but the learned part is reasoned once per knowledge version, so each new
        state of knowledge about the factors costs only the small program.
        """
        evidence = self._check_evidence(factors)
        areas = tuple(self.office.area_names)
        moves = MOVES
        table, worlds = self.context_table()
        keys, factor_probs = self.key_distribution(evidence)
        p = np.zeros((len(areas), len(moves), len(OUTCOMES)))
        for i, a in enumerate(areas):
            for k, pk in keys.get(a, {}).items():
                for j, m in enumerate(moves):
                    p[i, j] += pk * table[(a, m, k)]
        p = p / p.sum(axis=2, keepdims=True)
        return OutcomeModel(areas, moves, p, tuple(sorted(evidence.items())), factor_probs,
                            2, worlds)

    def outcome_model_single_program(self, factors: FactorEvidence | None = None
                                     ) -> OutcomeModel:
        """The same as `outcome_model`, as one plingo program with the evidence in it."""
        evidence = self._check_evidence(factors)
        areas = tuple(self.office.area_names)
        moves = MOVES
        atoms = [f"next({a},{m},{o})" for a in areas for m in moves for o in OUTCOMES]
        relevant = [f for f in self.office.factors if f.affects]
        answer = plingo_adapter.query(self.navigation_parts(evidence), origin="navigation model",
                                      marginals=[("next", 3), ("curr_factor", 2)])
        got = answer.probabilities
        p = np.array([got.get(a, 0.0) for a in atoms]).reshape(
            len(areas), len(moves), len(OUTCOMES))
        p = p / p.sum(axis=2, keepdims=True)
        factor_probs = {f.name: {v: got.get(f"curr_factor({f.name},{v})", 0.0)
                                 for v in f.values} for f in relevant}
        return OutcomeModel(areas, moves, p, tuple(sorted(evidence.items())), factor_probs,
                            1, answer.worlds)

    def success_rates(self, factors: FactorEvidence | None = None) -> dict[tuple[str, str], float]:
        """The (reasoned) probability that a move goes as intended, per (area, move)."""
        model = self.outcome_model(factors)
        return {(a, m): float(model.probs[i, j, 0]) for i, a in enumerate(model.areas)
                for j, m in enumerate(model.moves)}

    def navigation_model(self, factors: FactorEvidence | None = None) -> GridMDP:
        """Procedure 2: the task-oriented grid MDP over the robot's cell.

        Its transitions are reasoned from the learned pr-atoms and what is known of the factors
        (`factors`, e.g. ``{"time": ["morning", "noon"]}``). It has no goal: set one with
        `GridMDP.with_goal`.
        """
        return build_navigation_mdp(self.office, self.outcome_model(factors))

    def _table(self, factors: FactorEvidence | None) -> NavigationTable:
        evidence = self._check_evidence(factors)
        key = (self.version, self.learned_program(), tuple(sorted(evidence.items())))
        with self._lock:
            cached = self._tables.get(key)
        if cached is None:
            places = sorted(set(self.vocabulary.rooms))
            cached = navigation_table(self.office, self.navigation_model(evidence), places)
            with self._lock:
                self._tables = {key: cached}
        return cached

    def navigation_success(self, start: str, goal: str, factors: FactorEvidence | None = None
                           ) -> float:
        """P^N(start, goal) between two regions ("shop" or a room) under a delivery leg's policy.

        Raises:
            MapError: unknown region.
        """
        if start == SHOP and goal != SHOP:
            self.office.region(goal)
            if goal in self.vocabulary.rooms:
                return self._table(factors).to_room[goal]
        if goal == SHOP and start != SHOP and start in self.vocabulary.rooms:
            return self._table(factors).to_shop[start]
        s, g = self.office.region(start).anchor, self.office.region(goal).anchor
        return navigation_success(self.navigation_model(factors), s, g,
                                  default_horizon(self.office))

    def delivery_success(self, factors: FactorEvidence | None = None) -> np.ndarray:
        """T^D[i, j] = P(fulfil request i | serve request j), shape (n, n), from P^N.

        Before anything is learned every context has P-log's default (uniform outcomes, a
        fifth of them traps), so P^N and T^D are near 0: check `learned().known()` first.
        """
        return delivery_matrix(self.requests(), self._table(factors))

    def update(self, learned: LearnedKnowledge) -> int:
        """Merge a learning session's counts (store refresh rule) and write a new version.

        Raises:
            KnowledgeError: the knowledge base has no state directory.
        """
        if self._store is None:
            raise KnowledgeError("cannot save learned knowledge: no state directory")
        with self._lock:
            merged = self._learned.merge(learned)
            self._store.save(merged)
            self._learned, self._learned_lp = self._store.load()
            self.version = self._learned.version
            return self.version


__all__ = ["OPEN", "KnowledgeBase", "OutcomeModel", "program_text"]

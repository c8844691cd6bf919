"""Property: any learned knowledge round-trips through the store and its pr-atoms are exact."""

import re
import tempfile
from fractions import Fraction
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from reasoning.store import (
    OUTCOMES,
    Context,
    KnowledgeStore,
    LearnedKnowledge,
    OutcomeCounts,
    pr_atoms,
)

AREAS = st.sampled_from(["open", "ba1", "elevator"])
MOVES = st.sampled_from(["up", "down", "left", "right"])
FACTORS = st.sampled_from([(), (("time", "morning"),), (("time", "noon"),)])
COUNTS = st.lists(st.integers(0, 50), min_size=len(OUTCOMES), max_size=len(OUTCOMES))


@st.composite
def learned(draw: st.DrawFn) -> LearnedKnowledge:
    table = draw(st.dictionaries(st.tuples(AREAS, FACTORS, MOVES), COUNTS, max_size=12))
    entries = tuple(OutcomeCounts(Context(a, f, m), tuple(c))
                    for (a, f, m), c in sorted(table.items()))
    return LearnedKnowledge("p_map", entries, known_threshold=draw(st.integers(1, 10)))


@settings(max_examples=20, deadline=None)
@given(learned())
def test_round_trip_and_exact_rates(knowledge: LearnedKnowledge) -> None:
    with tempfile.TemporaryDirectory() as d:
        store = KnowledgeStore(Path(d), "p_map")
        saved = store.save(knowledge)
        loaded, text = store.load()
    assert loaded == saved
    sums: dict[str, Fraction] = {}
    for m in re.finditer(r'move_outcome\((\w+),(\w+),(\w+),\w+\) \} = "(\d+)/(\d+)"', text):
        key = ",".join(m.group(1, 2, 3))
        sums[key] = sums.get(key, Fraction(0)) + Fraction(int(m.group(4)), int(m.group(5)))
    assert all(v == 1 for v in sums.values())
    groups = {(e.context.area, e.context.factors) for e in knowledge.known()}
    assert len(sums) == 4 * len(groups)  # every move of a known (area, factors): learned or backoff
    assert pr_atoms(saved) == text

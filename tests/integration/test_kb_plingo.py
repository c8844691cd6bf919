"""Golden answers of the plingo adapter against hand-computed P-log probabilities (real plingo)."""

import tempfile
from pathlib import Path

import pytest

from bus.errors import KnowledgeError
from reasoning import plingo_adapter as pa

DIE = """
face(1..6).
&random { roll(F) : face(F) }.
&pr { roll(6) } = "1/2".
even :- roll(F), F \\ 2 = 0.
"""

# rain -> wet grass; P(rain)=3/10, P(wet|rain)=9/10, P(wet|~rain)=1/5.
RAIN = """
bool(t;f).
&random { rain(B) : bool(B) }.
&pr { rain(t) } = "3/10".
&random { wet(B) : bool(B) }.
&pr { wet(t) } = "9/10" :- rain(t).
&pr { wet(t) } = "1/5" :- rain(f).
"""


def test_loaded_die_default_mass_is_shared_uniformly() -> None:
    ans = pa.query(DIE, ["roll(6)", "roll(1)", "even"])
    assert ans.worlds == 6
    assert ans.probabilities["roll(6)"] == pytest.approx(0.5, abs=1e-4)
    assert ans.probabilities["roll(1)"] == pytest.approx(0.1, abs=1e-4)
    assert ans.probabilities["even"] == pytest.approx(0.7, abs=1e-4)  # 0.5 + 0.1 + 0.1


def test_observation_conditions_the_die() -> None:
    ans = pa.query(DIE + "&obs { roll(6) } = false.", ["roll(2)", "even"])
    assert ans.probabilities["roll(2)"] == pytest.approx(0.2, abs=1e-4)  # 0.1 / 0.5
    assert ans.probabilities["even"] == pytest.approx(0.4, abs=1e-4)


def test_observation_and_intervention_differ() -> None:
    prior = pa.query(RAIN, ["rain(t)", "wet(t)"]).probabilities
    assert prior["wet(t)"] == pytest.approx(0.3 * 0.9 + 0.7 * 0.2, abs=1e-4)
    seen = pa.query(RAIN + "&obs { wet(t) }.", ["rain(t)"]).probabilities
    assert seen["rain(t)"] == pytest.approx(0.27 / 0.41, abs=1e-4)  # Bayes: 0.6585
    done = pa.query(RAIN + "&do { wet(t) }.", ["rain(t)"]).probabilities
    assert done["rain(t)"] == pytest.approx(0.3, abs=1e-4)  # making it wet says nothing of rain


def test_non_ground_query_rules_and_canonical_keys() -> None:
    ans = pa.query(DIE + "&query(roll(F)) :- face(F).", ["roll( 6 )"])
    assert set(ans.probabilities) == {f"roll({f})" for f in range(1, 7)}
    assert sum(ans.probabilities.values()) == pytest.approx(1.0, abs=1e-4)


def test_answers_are_cached_by_program_text() -> None:
    pa.cache_clear()
    a = pa.query(RAIN, ["rain(t)"])
    b = pa.query(RAIN, ["rain(t)"])
    assert a is b
    c = pa.query(RAIN + "\n", ["rain(t)"])
    assert c is not a and c.probabilities == a.probabilities


def test_each_call_leaves_no_temporary_directory() -> None:
    tmp = Path(tempfile.gettempdir())
    before = set(tmp.iterdir())
    pa.cache_clear()
    pa.query(DIE, ["even"])
    pa.facts(DIE, [("face", 1)])
    assert set(tmp.iterdir()) == before


def test_syntax_error_is_one_line_naming_the_origin() -> None:
    with pytest.raises(KnowledgeError, match=r"^P-log program rejected: extra\.lp:\d+:") as exc:
        pa.query("person(dana", origin="extra.lp")
    assert "\n" not in str(exc.value)
    with pytest.raises(KnowledgeError, match=r"extra\.lp"):
        pa.check_syntax("person(dana", origin="extra.lp")


def test_inconsistent_evidence_is_a_knowledge_error() -> None:
    with pytest.raises(KnowledgeError, match="no possible world"):
        pa.query(RAIN + "&obs { rain(t) }. &obs { rain(f) }.", ["rain(t)"], origin="x")


def test_facts_skip_plog_rules() -> None:
    found = pa.facts(RAIN + "office(bob, room2).", [("bool", 1), ("office", 2)])
    assert found[("bool", 1)] == [("f",), ("t",)]
    assert found[("office", 2)] == [("bob", "room2")]


def test_in_process_answers_match_the_plingo_command(tmp_path: Path) -> None:
    """The adapter reproduces what plingo's own command line prints for the same program."""
    import re
    import subprocess
    import sys

    plingo = Path(sys.executable).parent / "plingo"
    if not plingo.exists():
        pytest.skip("plingo console script not installed next to the interpreter")
    program = RAIN + "&obs { wet(t) }.\n&query(rain(t)).\n&query(wet(t)).\n"
    path = tmp_path / "rain.lp"
    path.write_text(program)
    out = subprocess.run([str(plingo), "--frontend=plog", str(path)], capture_output=True,
                         text=True, timeout=60).stdout
    printed = {m.group(1): float(m.group(2)) for m in re.finditer(r"^(\S+\)): ([0-9.]+)$", out,
                                                                     re.M)}
    ours = pa.query(program).probabilities
    assert set(printed) == {"rain(t)", "wet(t)"}
    for atom, p in printed.items():
        assert ours[atom] == pytest.approx(p, abs=1e-5)

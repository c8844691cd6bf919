"""The knowledge base's queries on real plingo: request prior, --kb extension, factors."""

from pathlib import Path

import numpy as np
import pytest

from bus.errors import BadInputError, KnowledgeError
from reasoning.kb import KnowledgeBase
from reasoning.requests import Request
from sim_world.office_map import OfficeMap, load_map

DATA = Path(__file__).resolve().parents[1] / "unit" / "reasoning" / "data"


@pytest.fixture(scope="module")
def office() -> OfficeMap:
    return load_map(DATA / "tiny_office.toml")


@pytest.fixture(scope="module")
def kb(office: OfficeMap) -> KnowledgeBase:
    return KnowledgeBase.load(office)


def _marginal(kb: KnowledgeBase, prior: np.ndarray, slot: str) -> dict[str, float]:
    out: dict[str, float] = {}
    for r, p in zip(kb.requests(), prior, strict=True):
        out[getattr(r, slot)] = out.get(getattr(r, slot), 0.0) + float(p)
    return out


def test_vocabulary_and_thirty_requests(kb: KnowledgeBase) -> None:
    assert kb.vocabulary.items == ("coffee", "coke", "soda")
    assert kb.vocabulary.persons == ("bob", "john")
    assert kb.vocabulary.rooms == ("room1", "room2", "room3", "room4", "room5")
    reqs = kb.requests()
    assert len(reqs) == 30 and len(set(reqs)) == 30
    assert reqs == sorted(reqs)


def test_prior_is_normalised_and_favours_own_office(kb: KnowledgeBase) -> None:
    prior = kb.request_prior()
    assert prior.shape == (30,)
    assert prior.sum() == pytest.approx(1.0)
    assert (prior > 0).all()
    p = dict(zip(kb.requests(), prior, strict=True))
    # hand-computed: P(room) = 1/5, P(item) = 1/3; the room's owner 3/5, the other person 2/5;
    # a room nobody owns: 1/2 each
    assert p[Request("coke", "room2", "bob")] == pytest.approx(0.2 / 3 * 0.6, abs=1e-4)
    assert p[Request("coke", "room2", "john")] == pytest.approx(0.2 / 3 * 0.4, abs=1e-4)
    assert p[Request("coke", "room3", "bob")] == pytest.approx(0.2 / 3 * 0.5, abs=1e-4)
    assert p[Request("coke", "room2", "bob")] > p[Request("coke", "room2", "john")]
    assert p[Request("coke", "room1", "john")] > p[Request("coke", "room1", "bob")]


def test_marginals_uniform_where_joint_is_not(kb: KnowledgeBase) -> None:
    prior = kb.request_prior()
    for slot in ("item", "person", "room"):  # as in the paper's Figure 6
        values = list(_marginal(kb, prior, slot).values())
        assert np.allclose(values, values[0], atol=1e-4)
    assert prior.max() / prior.min() == pytest.approx(1.5, rel=1e-3)  # the joint is not uniform


def test_kb_file_adds_a_person_everywhere(office: OfficeMap, tmp_path: Path) -> None:
    extra = tmp_path / "dana.lp"
    extra.write_text("person(dana). office(dana, room3).\n")
    kb = KnowledgeBase.load(office, [extra])
    assert "dana" in kb.vocabulary.persons
    reqs = kb.requests()
    assert len(reqs) == 45
    prior = dict(zip(reqs, kb.request_prior(), strict=True))
    # room 1/5, item 1/3, the room's owner 3/5 (the other two persons share 2/5)
    assert prior[Request("soda", "room3", "dana")] == pytest.approx(1 / 5 / 3 * 0.6, abs=1e-4)
    assert prior[Request("soda", "room3", "dana")] > prior[Request("soda", "room2", "dana")]


def test_bad_kb_files_are_one_line_errors(office: OfficeMap, tmp_path: Path) -> None:
    bad = tmp_path / "bad.lp"
    bad.write_text("person(dana.\n")
    with pytest.raises(KnowledgeError, match=r"bad\.lp:1:"):
        KnowledgeBase.load(office, [bad])
    ghost = tmp_path / "ghost.lp"
    ghost.write_text("room(room9).\n")
    with pytest.raises(KnowledgeError, match="room room9 has no region on map tiny_office"):
        KnowledgeBase.load(office, [ghost])
    two = tmp_path / "two.lp"
    two.write_text("office(bob, room4).\n")
    with pytest.raises(KnowledgeError, match="bob has two offices"):
        KnowledgeBase.load(office, [two])
    with pytest.raises(KnowledgeError, match="cannot read"):
        KnowledgeBase.load(office, [tmp_path / "missing.lp"])


def test_factor_distribution_with_evidence(kb: KnowledgeBase) -> None:
    prior = kb.factor_distribution("time")
    assert prior == pytest.approx({"morning": 1 / 3, "noon": 1 / 3, "afternoon": 1 / 3}, abs=1e-4)
    d = kb.factor_distribution("time", ["morning", "noon"])
    assert d == pytest.approx({"morning": 0.5, "noon": 0.5, "afternoon": 0.0}, abs=1e-4)
    with pytest.raises(BadInputError, match="unknown factor 'weather'"):
        kb.factor_distribution("weather")
    with pytest.raises(BadInputError, match="'midnight' is not one of"):
        kb.factor_distribution("time", ["midnight"])


def test_factor_prior_from_a_kb_file(office: OfficeMap, tmp_path: Path) -> None:
    extra = tmp_path / "mornings.lp"
    extra.write_text('&pr { curr_factor(time, morning) } = "1/2".\n')
    kb = KnowledgeBase.load(office, [extra])
    d = kb.factor_distribution("time", ["morning", "noon"])
    assert d["morning"] == pytest.approx(0.5 / 0.75, abs=1e-4)  # (1/2) / (1/2 + 1/4)

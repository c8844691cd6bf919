"""The building's knowledge on real plingo: rooms from the map, 50 people, and bad people files."""

from __future__ import annotations

from pathlib import Path

import pytest

import sim_world
from bus.errors import KnowledgeError
from reasoning.kb import KnowledgeBase
from reasoning.requests import Request
from sim_world.office_map import OfficeMap, load_map

ROOT = Path(__file__).resolve().parents[2]
BUILDING = Path(sim_world.__file__).resolve().parent / "maps" / "building.toml"
PEOPLE = ROOT / "examples" / "building-people.lp"


@pytest.fixture(scope="module")
def building() -> OfficeMap:
    return load_map(BUILDING)


def _kb(building: OfficeMap, tmp_path: Path, text: str) -> KnowledgeBase:
    path = tmp_path / "people.lp"
    path.write_text(text)
    return KnowledgeBase.load(building, [path])


def test_the_default_knowledge_holds_in_the_building_with_the_maps_rooms(
        building: OfficeMap) -> None:
    kb = KnowledgeBase.load(building)
    assert kb.vocabulary.rooms == tuple(building.rooms)  # every room, in the map's order
    assert kb.offices == {"bob": "room2", "john": "room1"}
    assert len(kb.requests()) == 3 * 30 * 2


def test_the_people_file_gives_fifty_people_five_items_and_7500_requests(
        building: OfficeMap) -> None:
    kb = KnowledgeBase.load(building, [PEOPLE])
    v = kb.vocabulary
    assert (len(v.items), len(v.rooms), len(v.persons)) == (5, 30, 50)
    assert set(kb.offices) == set(v.persons)
    assert set(kb.offices.values()) == set(building.rooms)  # nobody's office is off the map
    assert len(kb.requests()) == 7500


def test_the_owners_of_a_shared_office_split_the_owner_preference(building: OfficeMap,
                                                                   tmp_path: Path) -> None:
    kb = _kb(building, tmp_path, "person(dana; eve). office(dana, room9). office(eve, room9).\n")
    prior = dict(zip(kb.requests(), kb.request_prior(), strict=True))
    room = 1 / 3 / 30  # item and room are uniform
    assert prior[Request("coke", "room9", "dana")] == pytest.approx(room * 0.3, abs=1e-4)
    assert prior[Request("coke", "room9", "eve")] == pytest.approx(room * 0.3, abs=1e-4)
    # the other two people share the rest of room9's person probability
    assert prior[Request("coke", "room9", "bob")] == pytest.approx(room * 0.2, abs=1e-4)
    assert prior[Request("coke", "room2", "bob")] == pytest.approx(room * 0.6, abs=1e-4)


@pytest.mark.parametrize(("text", "says"), [
    ("person(dana).\noffice(dana, room31).\n",
     r"people\.lp:2: office\(dana, room31\) names room room31, which map building lacks"),
    ("person(dana; eve).\n\nperson(dana).\n",
     r"people\.lp:3: person dana is declared twice \(first at .*people\.lp:1\)"),
    ("person(dana).\noffice(dana, room3).\noffice(dana, room4).\n", "dana has two offices"),
    ("office(zed, room3).\n", r"people\.lp:1: office\(zed, room3\) names zed, who is not a "
                              r"person/1"),
    ('person("x٣").\n', "person \"x٣\" cannot be spoken .*'٣' is not made of letters"),
    ("person(yes).\n", "person yes cannot be spoken as a value: 'yes' is a yes/no word"),
    ("person(coke).\n", "person coke cannot be told from item coke"),
    ('person("?!").\n', r"person \"\?!\" cannot be spoken \(its name has no letters\)"),
    ("room(lab).\n", "room lab has no region on map building"),
])
def test_a_bad_people_file_is_one_line_naming_the_problem(building: OfficeMap, tmp_path: Path,
                                                          text: str, says: str) -> None:
    with pytest.raises(KnowledgeError, match=says) as err:
        _kb(building, tmp_path, text)
    assert "\n" not in str(err.value)


def test_the_default_office_on_a_map_without_its_rooms_is_a_clear_error(tmp_path: Path) -> None:
    from tests.fixtures.maps import corridor_map

    with pytest.raises(KnowledgeError, match=r"office\(bob, room2\) names room room2, which map "
                                             r"corridor lacks \(rooms: room1\)"):
        KnowledgeBase.load(corridor_map())

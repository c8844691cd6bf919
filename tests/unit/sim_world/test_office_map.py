"""The map loader: the bundled offices and one clear error per kind of bad file."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from bus.errors import MapError
from sim_world.office_map import OPEN, default_map_path, load_map, parse_map


@pytest.fixture(scope="module")
def small_doc() -> dict:
    return tomllib.loads(default_map_path("small").read_text())


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "bad.toml"
    p.write_text(text)
    return p


@pytest.mark.parametrize(("size", "n"), [("small", 30), ("large", 50)])
def test_bundled_offices_follow_the_paper(size: str, n: int) -> None:
    m = load_map(default_map_path(size))
    assert (m.width, m.height) == (n, n)
    assert sorted(m.rooms) == ["room1", "room2", "room3", "room4", "room5"]
    assert [ba.name for ba in m.blocking_areas] == ["ba1", "ba2", "ba3", "ba4"]
    assert m.factors[0].name == "time"
    assert m.factors[0].values == ("morning", "noon", "afternoon")
    assert "elevator" in m.factors[0].affects
    d = m.distances_from(m.shop.anchor)
    steps = {r: int(d[m.rooms[r].anchor[1], m.rooms[r].anchor[0]]) for r in m.rooms}
    assert min(steps, key=steps.__getitem__) == "room4"
    assert all(v > 0 for v in steps.values())
    # morning makes the elevator worse than the afternoon
    dyn = m.dynamics
    assert dyn.success_in("elevator", {"time": "morning"}) < dyn.success_in(
        "elevator", {"time": "afternoon"})


def _reachable_without(m, goal, banned: set[str]) -> bool:
    free = m.free.copy()
    for name in banned:
        for x, y in m.areas[name]:
            free[y, x] = False
    from sim_world.map_model import bfs_distances

    d = bfs_distances(free, m.shop.anchor)
    return bool(d[goal[1], goal[0]] >= 0)


@pytest.mark.parametrize("size", ["small", "large"])
def test_route_structure(size: str) -> None:
    m = load_map(default_map_path(size))
    bas = {ba.name for ba in m.blocking_areas}
    # every delivery crosses a blocking area (ba4 outside the shop's door), as in the paper
    for room in m.rooms.values():
        assert not _reachable_without(m, room.anchor, bas)
    # room1 needs only ba4; room2 needs more (ba1, or ba2 on the long way round)
    assert _reachable_without(m, m.rooms["room1"].anchor, bas - {"ba4"})
    assert not _reachable_without(m, m.rooms["room2"].anchor, {"ba1", "ba2"})
    # room5 needs ba3 on top of ba4
    assert not _reachable_without(m, m.rooms["room5"].anchor, {"ba3"})


def test_default_and_geometry_helpers() -> None:
    m = load_map()
    assert m.name == "office_small"
    assert m.area_of(m.shop.anchor) == OPEN
    ba1 = m.blocking_area("ba1")
    assert m.area_of(next(iter(ba1.cells))) == "ba1"
    assert m.region("shop") is m.shop
    assert m.region("room2").name == "room2"
    assert m.cell_center((0, 0)) == (0.25, 0.25)
    assert m.cell_at(0.74, 0.26) == (1, 0)
    walls = np.zeros_like(m.free)
    for x0, y0, x1, y1 in m.wall_boxes():
        assert not walls[y0:y1 + 1, x0:x1 + 1].any()
        walls[y0:y1 + 1, x0:x1 + 1] = True
    np.testing.assert_array_equal(walls, m.wall_cells)
    m2 = m.with_blocking_rate(0.7)
    assert all(ba.blocking_rate == 0.7 for ba in m2.blocking_areas)
    assert m.blocking_areas[0].blocking_rate == 0.3
    assert m2.blocking_grid().max() == pytest.approx(0.7)
    with pytest.raises(MapError, match="no region 'kitchen'"):
        m.region("kitchen")
    with pytest.raises(MapError, match="not in"):
        m.with_blocking_rate(1.5)
    with pytest.raises(ValueError):
        m.free[0, 0] = True


def _bad(small_doc: dict, **patch) -> dict:
    import copy

    doc = copy.deepcopy(small_doc)
    for path, value in patch.items():
        keys = path.split("__")
        t = doc
        for k in keys[:-1]:
            t = t[int(k)] if isinstance(t, list) else t[k]
        if value is None:
            del t[keys[-1]]
        else:
            t[keys[-1]] = value
    return doc


@pytest.mark.parametrize(
    ("patch", "message"),
    [
        ({"colour": "red"}, r"unknown key 'colour' in the map"),
        ({"rooms__room1__size": 3}, r"unknown key 'size' in rooms.room1"),
        ({"rooms__room1__rects": [[1, 21, 9, 31]]}, r"outside the 30x30 grid"),
        ({"rooms__room1__rects": [[1, 19, 9, 28]]}, r"rooms.room1 covers wall cell"),
        ({"rooms__room1__anchor": [3, 25]}, r"^<map>: room1 .* is unreachable from the shop$"),
        ({"areas__elevator__rects": [[0, 13, 7, 16]]}, r"areas.elevator covers wall cell"),
        ({"blocking_areas__0__blocking_rate": 1.2}, r"blocking_rate must be in \[0, 1\]"),
        ({"rooms__room2__anchor": [3, 21]}, r"not one of the region's cells"),
        ({"factors__0__affects": ["lobby"]}, r"affects unknown area 'lobby'"),
        ({"dynamics__trap": None}, r"dynamics lacks the required key 'trap'"),
        ({"width": "wide"}, r"width must be an integer"),
        ({"doors": [[5, 5, 5, 5]]}, r"doors\[0\] \[5, 5, 5, 5\] is not cut into a wall"),
    ],
)
def test_bad_maps_are_rejected_with_one_line(small_doc: dict, patch: dict, message: str) -> None:
    if "rooms__room1__anchor" in patch:
        # wall room1 off: close its door so its anchor is unreachable
        patch = {**patch, "doors": [d for d in small_doc["doors"] if d[1] != 20 or d[0] > 10]}
    with pytest.raises(MapError, match=message) as info:
        parse_map(_bad(small_doc, **patch))
    assert "\n" not in str(info.value)


def test_bad_file_names_the_file(tmp_path: Path) -> None:
    p = _write(tmp_path, "width = 30\n[[[")
    with pytest.raises(MapError, match=r"bad.toml: not valid TOML"):
        load_map(p)
    with pytest.raises(MapError, match=r"cannot read map file"):
        load_map(tmp_path / "missing.toml")
    text = default_map_path("small").read_text()
    text = text.replace("[rooms.room5]", "[rooms.room5]\nfloor = 2")
    p.write_text(text)
    with pytest.raises(MapError, match=r"^.*bad.toml: unknown key 'floor' in rooms.room5"):
        load_map(p)
    with pytest.raises(MapError, match="unknown map size"):
        default_map_path("huge")


def test_effect_on_unaffected_area_is_rejected(small_doc: dict) -> None:
    doc = _bad(small_doc)
    doc["dynamics"]["effects"]["time"]["morning"]["ba1"] = 0.5
    with pytest.raises(MapError, match="factor time does not affect area 'ba1'"):
        parse_map(doc)
    doc = _bad(small_doc)
    doc["dynamics"]["effects"]["time"]["midnight"] = {}
    with pytest.raises(MapError, match="'midnight' is not a value of factor time"):
        parse_map(doc)


def test_the_documented_example_is_a_valid_map() -> None:
    import sim_world.office_map as om

    block = (om.__doc__ or "").split("```toml")[1].split("```")[0]
    m = parse_map(tomllib.loads(block))
    assert sorted(m.rooms) == ["room1"]
    assert m.dynamics.success_in("elevator", {"time": "morning"}) == pytest.approx(0.45)

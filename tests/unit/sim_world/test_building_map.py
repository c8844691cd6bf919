"""The building of issue 16: 30 rooms along corridors, every one reachable from the shop."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import sim_world
from sim_world.map_model import bfs_distances
from sim_world.office_map import OfficeMap, load_map

BUILDING = Path(sim_world.__file__).resolve().parent / "maps" / "building.toml"


@pytest.fixture(scope="module")
def building() -> OfficeMap:
    return load_map(BUILDING)


def test_the_building_has_thirty_rooms_a_shop_an_elevator_and_walkers(building: OfficeMap
                                                                       ) -> None:
    assert building.name == "building"
    assert list(building.rooms) == [f"room{i}" for i in range(1, 31)]
    assert "elevator" in building.areas
    assert [f.name for f in building.factors] == ["time"]
    assert "elevator" in building.factors[0].affects
    assert len(building.blocking_areas) >= 4
    assert all(ba.walkers > 0 for ba in building.blocking_areas)
    # the elevator is busy in the morning, as in the default office
    dyn = building.dynamics
    assert dyn.success_in("elevator", {"time": "morning"}) < dyn.success_in(
        "elevator", {"time": "afternoon"})


def test_every_cell_of_every_room_is_reachable_from_the_shop(building: OfficeMap) -> None:
    d = bfs_distances(building.free, building.shop.anchor)
    for name, room in building.rooms.items():
        unreached = [c for c in room.cells if d[c[1], c[0]] < 0]
        assert not unreached, f"{name}: {len(unreached)} cells not reachable from the shop"
    assert (d[building.free] >= 0).all()  # no sealed-off pocket anywhere


def test_every_delivery_leaves_through_ba1_and_far_rooms_are_farther(building: OfficeMap
                                                                      ) -> None:
    ba1 = next(ba for ba in building.blocking_areas if ba.name == "ba1")
    free = building.free.copy()
    for x, y in ba1.cells:
        free[y, x] = False
    d = bfs_distances(free, building.shop.anchor)
    assert all(d[r.anchor[1], r.anchor[0]] < 0 for r in building.rooms.values())
    steps = building.distances_from(building.shop.anchor)
    near = steps[building.rooms["room1"].anchor[1], building.rooms["room1"].anchor[0]]
    far = steps[building.rooms["room30"].anchor[1], building.rooms["room30"].anchor[0]]
    assert 0 < near < far


def test_the_building_stays_within_what_the_learners_and_the_world_handle(
        building: OfficeMap) -> None:
    # about the default large office's 2,500 cells: R-Max, value iteration and the EKF's map
    # field were sized for that (docs/building.md has the measured figures)
    assert building.width * building.height <= 2500
    assert int(np.count_nonzero(building.free)) < 2000
    assert building.cell_size == 0.5  # the robot's 0.5 m cells: doors of 2 cells fit it

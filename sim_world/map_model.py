"""The office map's value types: regions, blocking areas, factors, true dynamics, `OfficeMap`.

`sim_world.office_map` loads them from a map file (its docstring documents the format) and
re-exports every name here; import them from there.
"""

from __future__ import annotations

import dataclasses
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from bus.errors import MapError

Cell = tuple[int, int]
Rect = tuple[int, int, int, int]
OPEN = "open"
"""The area name of a cell in no named area."""
SHOP = "shop"
"""The region name of the shop, where every delivery starts (the map's ``[shop]`` table)."""


@dataclass(frozen=True, slots=True)
class Region:
    """The shop or a room."""

    name: str
    cells: frozenset[Cell]
    anchor: Cell
    """The cell a navigation task starts/ends at (just inside the door)."""


@dataclass(frozen=True, slots=True)
class BlockingArea:
    """Cells where walkers block the robot's moves."""

    name: str
    cells: frozenset[Cell]
    walkers: int
    blocking_rate: float
    """br: probability that walkers block a move through the area."""


@dataclass(frozen=True, slots=True)
class Factor:
    """An exogenous variable, e.g. the time of day."""

    name: str
    values: tuple[str, ...]
    affects: tuple[str, ...]
    """Names of the areas whose navigation the factor changes."""


@dataclass(frozen=True, slots=True)
class TrueDynamics:
    """The simulator's ground truth of move outcomes; learners must never read it."""

    success: float
    """Success of an unblocked move in an area without its own entry."""
    veer: float
    """Share of unsuccessful unblocked moves that veer (half left, half right); rest stay."""
    trap: float
    """Share of walker blocks that trap the robot (episode fails); the rest stay."""
    area_success: Mapping[str, float]
    effects: Mapping[str, Mapping[str, Mapping[str, float]]]
    """factor -> value -> area -> multiplier on the success of moves in that area."""

    def success_in(self, area: str, factors: Mapping[str, str] | None = None) -> float:
        """Success probability of an unblocked move in `area` under the given factor values."""
        p = self.area_success.get(area, self.success)
        for fname, value in (factors or {}).items():
            p *= self.effects.get(fname, {}).get(value, {}).get(area, 1.0)
        return float(min(1.0, max(0.0, p)))


@dataclass(frozen=True, slots=True, eq=False)
class OfficeMap:
    """An office: grid, walls, the shop, rooms, blocking areas, factors and the true dynamics."""

    name: str
    source: Path | None
    width: int
    height: int
    cell_size: float
    """Metres per cell."""
    free: np.ndarray
    """bool [height, width]; True = traversable (read-only)."""
    shop: Region
    rooms: Mapping[str, Region]
    blocking_areas: tuple[BlockingArea, ...]
    factors: tuple[Factor, ...]
    areas: Mapping[str, frozenset[Cell]]
    """Every named area, blocking areas included."""
    dynamics: TrueDynamics
    walls: tuple[Rect, ...] = ()
    """Wall rectangles as written in the file (doors not yet cut)."""
    doors: tuple[Rect, ...] = ()
    """Door rectangles (gaps cut into the walls)."""
    _area_index: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), np.int16))
    _area_names: tuple[str, ...] = ()

    @property
    def wall_cells(self) -> np.ndarray:
        """Wall mask, bool [height, width]: True where a wall is (the complement of `free`)."""
        return ~self.free

    @property
    def area_names(self) -> tuple[str, ...]:
        """All area names, index 0 being ``"open"``; see `area_grid`."""
        return self._area_names

    @property
    def area_grid(self) -> np.ndarray:
        """int16 [height, width]: index into `area_names` of each cell's area (0 = open)."""
        return self._area_index

    def area_of(self, cell: Cell) -> str:
        """The name of the area the cell is in, ``"open"`` when in no named area."""
        x, y = cell
        if not (0 <= x < self.width and 0 <= y < self.height):
            raise ValueError(f"cell {cell} is outside the {self.width}x{self.height} grid")
        return self._area_names[int(self._area_index[y, x])]

    @property
    def region_names(self) -> tuple[str, ...]:
        """`SHOP`, then every room in the map's order."""
        return (SHOP, *self.rooms)

    def anchors(self) -> dict[str, Cell]:
        """Region name -> its anchor cell, for the shop and every room."""
        return {name: self.region(name).anchor for name in self.region_names}

    def region(self, name: str) -> Region:
        """The shop (`SHOP`) or the room of that name."""
        if name == SHOP:
            return self.shop
        if name in self.rooms:
            return self.rooms[name]
        known = ", ".join(self.region_names)
        raise MapError(f"{self._label()}: no region {name!r} (known: {known})")

    def blocking_area(self, name: str) -> BlockingArea:
        """The blocking area of that name."""
        for ba in self.blocking_areas:
            if ba.name == name:
                return ba
        raise MapError(f"{self._label()}: no blocking area {name!r}")

    def with_blocking_rate(self, br: float) -> OfficeMap:
        """The same office with every blocking area's rate set to `br`."""
        if not 0.0 <= br <= 1.0:
            raise MapError(f"{self._label()}: blocking rate {br} is not in [0, 1]")
        bas = tuple(dataclasses.replace(ba, blocking_rate=float(br)) for ba in self.blocking_areas)
        return dataclasses.replace(self, blocking_areas=bas)

    def with_trap(self, trap: float) -> OfficeMap:
        """The same office whose walkers trap the robot in share `trap` of their blocks."""
        if not 0.0 <= trap <= 1.0:
            raise MapError(f"{self._label()}: trap share {trap} is not in [0, 1]")
        dynamics = dataclasses.replace(self.dynamics, trap=float(trap))
        return dataclasses.replace(self, dynamics=dynamics)

    def blocking_grid(self) -> np.ndarray:
        """Blocking rate of each cell, float [height, width] (0 outside blocking areas)."""
        grid = np.zeros((self.height, self.width))
        for ba in self.blocking_areas:
            for x, y in ba.cells:
                grid[y, x] = ba.blocking_rate
        return grid

    def cell_center(self, cell: Cell) -> tuple[float, float]:
        """World coordinates (metres) of a cell's centre."""
        return ((cell[0] + 0.5) * self.cell_size, (cell[1] + 0.5) * self.cell_size)

    def cell_at(self, x: float, y: float) -> Cell:
        """The cell containing the world point (x, y) in metres (may lie outside the grid)."""
        return (int(np.floor(x / self.cell_size)), int(np.floor(y / self.cell_size)))

    def is_free(self, cell: Cell) -> bool:
        """True when the cell is inside the grid and traversable."""
        x, y = cell
        return bool(0 <= x < self.width and 0 <= y < self.height and self.free[y, x])

    def wall_boxes(self) -> list[Rect]:
        """Wall cells (doors cut out) as disjoint rectangles, for extruding walls in 3-D."""
        return rectangles(~self.free)

    def distances_from(self, cell: Cell) -> np.ndarray:
        """BFS step counts from `cell` over free cells (4-connected); -1 where unreachable."""
        return bfs_distances(self.free, cell)

    def _label(self) -> str:
        return str(self.source) if self.source is not None else self.name



def bfs_distances(free: np.ndarray, start: Cell) -> np.ndarray:
    """BFS step counts from `start` over the True cells of `free` (4-connected); -1 elsewhere."""
    h, w = free.shape
    dist = np.full((h, w), -1, dtype=np.int32)
    sx, sy = start
    if not (0 <= sx < w and 0 <= sy < h and free[sy, sx]):
        return dist
    dist[sy, sx] = 0
    queue: deque[Cell] = deque([start])
    while queue:
        x, y = queue.popleft()
        d = dist[y, x] + 1
        for nx, ny in ((x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1)):
            if 0 <= nx < w and 0 <= ny < h and free[ny, nx] and dist[ny, nx] < 0:
                dist[ny, nx] = d
                queue.append((nx, ny))
    return dist


def rectangles(mask: np.ndarray) -> list[Rect]:
    """Greedy decomposition of a bool mask into disjoint inclusive rectangles."""
    left = mask.copy()
    h, w = mask.shape
    rects: list[Rect] = []
    for y in range(h):
        x = 0
        while x < w:
            if not left[y, x]:
                x += 1
                continue
            x1 = x
            while x1 + 1 < w and left[y, x1 + 1]:
                x1 += 1
            y1 = y
            while y1 + 1 < h and left[y1 + 1, x : x1 + 1].all():
                y1 += 1
            left[y : y1 + 1, x : x1 + 1] = False
            rects.append((x, y, x1, y1))
            x = x1 + 1
    return rects


def frozen_mapping(d: Mapping[str, Any]) -> Mapping[str, Any]:
    """A read-only view of a dict (used for the map's name -> thing tables)."""
    return MappingProxyType(dict(d))

"""The office map: load and validate a TOML map file into an immutable `OfficeMap`.

Map file format (TOML, version 1). Cells are ``(x, y)``, 0-based, x to the right, y up; every
rectangle is ``[x0, y0, x1, y1]`` with both corners included. Unknown keys are errors.

```toml
format = 1                 # optional; only 1 is known
name = "office_small"      # optional; default: the file's stem
width = 30                 # cells along x
height = 30                # cells along y
cell_size = 0.5            # metres per cell (cell (x, y) is centred at ((x+.5)*s, (y+.5)*s))

walls = [[0, 0, 29, 0], [0, 9, 29, 9]]   # rectangles of wall cells
doors = [[8, 9, 9, 9]]                    # gaps cut into walls (every door cell must be a wall)

[shop]                     # where every delivery starts
rects = [[1, 1, 9, 8]]     # the region's cells (free, inside the grid)
anchor = [8, 8]            # where navigation tasks start/end (just inside the door)

[rooms.room1]              # any number of rooms, by name
rects = [[1, 21, 9, 28]]
anchor = [3, 21]

[[blocking_areas]]         # walkers block moves through these cells with rate blocking_rate
name = "ba1"
rects = [[9, 17, 12, 19]]
walkers = 2
blocking_rate = 0.3        # br in [0, 1]

[areas.elevator]           # further named areas (no two areas share a cell)
rects = [[1, 13, 7, 16]]

[[factors]]                # exogenous variables and the areas whose navigation they change
name = "time"
values = ["morning", "noon", "afternoon"]
affects = ["elevator"]

[dynamics]                 # the TRUE world: only simulators read this, never a learner
success = 0.95             # probability that an unblocked move in open space goes as intended
veer = 0.6                 # share of the other outcomes that veer (half left, half right);
                           # the rest stay in place
trap = 0.1                 # share of walker blocks that trap the robot (the episode fails);
                           # the rest stay in place
area_success = { elevator = 0.9, ba1 = 0.9 }   # per-area success instead of `success`
[dynamics.effects.time.morning]                # factor -> value -> area -> multiplier
elevator = 0.5             # the elevator is busy in the morning (must be in the factor's affects)
```

A move from a cell in area ``A`` (``"open"`` when in no area) under factor values ``f`` is blocked
with probability ``br`` when ``A`` is a blocking area; a block traps the robot with share
``trap`` and otherwise leaves it in place. An unblocked move succeeds with probability
``area_success[A] * prod(effects[factor][f[factor]][A])`` (clipped to [0, 1]); otherwise it veers
to the left or right neighbour of its heading (share ``veer``) or stays. Moves into walls stay.
Every room anchor must be reachable from the shop anchor (4-connected free cells).
"""

from __future__ import annotations

import tomllib
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from bus.errors import MapError
from sim_world.map_model import (
    OPEN,
    SHOP,
    BlockingArea,
    Cell,
    Factor,
    OfficeMap,
    Rect,
    Region,
    TrueDynamics,
    bfs_distances,
    frozen_mapping,
)

__all__ = [
    "OPEN",
    "SHOP",
    "BlockingArea",
    "Cell",
    "Factor",
    "OfficeMap",
    "Rect",
    "Region",
    "TrueDynamics",
    "default_map_path",
    "load_map",
    "parse_map",
]

_MAPS_DIR = Path(__file__).resolve().parent / "maps"
_SIZES = {"small": "office_small.toml", "large": "office_large.toml"}
_TOP_KEYS = {
    "format", "name", "width", "height", "cell_size", "walls", "doors", "shop", "rooms",
    "blocking_areas", "areas", "factors", "dynamics",
}
_REQUIRED = ("width", "height", "cell_size", "shop", "rooms", "dynamics")


def default_map_path(size: str = "small") -> Path:
    """The path of a bundled office map: ``"small"`` (30x30) or ``"large"`` (50x50)."""
    if size not in _SIZES:
        raise MapError(f"unknown map size {size!r} (known: {', '.join(_SIZES)})")
    return _MAPS_DIR / _SIZES[size]


def load_map(path: Path | str | None = None) -> OfficeMap:
    """Load and validate a map file; None loads the default office (30x30).

    Raises:
        MapError: one line naming the file and the problem.
    """
    p = default_map_path("small") if path is None else Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise MapError(f"{p}: cannot read map file ({exc.strerror or exc})") from None
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise MapError(f"{p}: not valid TOML ({exc})") from None
    return parse_map(doc, source=p)


def parse_map(doc: Mapping[str, Any], source: Path | None = None) -> OfficeMap:
    """Validate a parsed TOML document into an `OfficeMap`.

    Raises:
        MapError: one line naming the file (or ``<map>``) and the problem.
    """
    label = str(source) if source is not None else "<map>"
    try:
        return _build(doc, source)
    except _Problem as exc:
        raise MapError(f"{label}: {exc}") from None


class _Problem(Exception):
    """A validation problem; `parse_map` prefixes the file name and raises MapError."""


def _keys(table: Any, where: str, allowed: Iterable[str], required: Iterable[str] = ()) -> None:
    if not isinstance(table, Mapping):
        raise _Problem(f"{where} must be a table")
    allowed = set(allowed)
    unknown = sorted(set(table) - allowed)
    if unknown:
        names = ", ".join(sorted(allowed))
        raise _Problem(f"unknown key {unknown[0]!r} in {where} (allowed: {names})")
    for key in required:
        if key not in table:
            raise _Problem(f"{where} lacks the required key {key!r}")


def _int(value: Any, where: str, lo: int = 0) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise _Problem(f"{where} must be an integer, not {value!r}")
    if value < lo:
        raise _Problem(f"{where} must be at least {lo}, not {value}")
    return value


def _prob(value: Any, where: str, hi: float = 1.0) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise _Problem(f"{where} must be a number, not {value!r}")
    if not 0.0 <= float(value) <= hi:
        raise _Problem(f"{where} must be in [0, {hi:g}], not {value}")
    return float(value)


def _str(value: Any, where: str) -> str:
    if not isinstance(value, str) or not value:
        raise _Problem(f"{where} must be a non-empty string, not {value!r}")
    return value


class _Grid:
    def __init__(self, width: int, height: int) -> None:
        self.width, self.height = width, height

    def rect(self, value: Any, where: str) -> Rect:
        if not isinstance(value, list) or len(value) != 4:
            raise _Problem(f"{where} must be a rectangle [x0, y0, x1, y1], not {value!r}")
        x0, y0, x1, y1 = (_int(v, where, lo=-(10**9)) for v in value)
        if x0 > x1 or y0 > y1:
            raise _Problem(f"{where} {value} has x0 > x1 or y0 > y1")
        if x0 < 0 or y0 < 0 or x1 >= self.width or y1 >= self.height:
            raise _Problem(f"{where} {value} is outside the {self.width}x{self.height} grid")
        return (x0, y0, x1, y1)

    def rects(self, value: Any, where: str) -> list[Rect]:
        if not isinstance(value, list) or not value:
            raise _Problem(f"{where} must be a non-empty list of rectangles")
        return [self.rect(r, f"{where}[{i}]") for i, r in enumerate(value)]

    def cell(self, value: Any, where: str) -> Cell:
        if not isinstance(value, list) or len(value) != 2:
            raise _Problem(f"{where} must be a cell [x, y], not {value!r}")
        x, y = (_int(v, where, lo=-(10**9)) for v in value)
        if not (0 <= x < self.width and 0 <= y < self.height):
            raise _Problem(f"{where} {value} is outside the {self.width}x{self.height} grid")
        return (x, y)


def _cells_of(rects: Iterable[Rect]) -> frozenset[Cell]:
    return frozenset(
        (x, y) for x0, y0, x1, y1 in rects for x in range(x0, x1 + 1) for y in range(y0, y1 + 1)
    )


def _on_free(cells: frozenset[Cell], free: np.ndarray, where: str) -> None:
    walls = sorted(c for c in cells if not free[c[1], c[0]])
    if walls:
        raise _Problem(f"{where} covers wall cell {list(walls[0])} ({len(walls)} wall cells)")


def _region(name: str, table: Any, where: str, grid: _Grid, free: np.ndarray) -> Region:
    _keys(table, where, ("rects", "anchor"), ("rects", "anchor"))
    cells = _cells_of(grid.rects(table["rects"], f"{where}.rects"))
    _on_free(cells, free, where)
    anchor = grid.cell(table["anchor"], f"{where}.anchor")
    if anchor not in cells:
        raise _Problem(f"{where}.anchor {list(anchor)} is not one of the region's cells")
    return Region(name=name, cells=cells, anchor=anchor)


def _build(doc: Mapping[str, Any], source: Path | None) -> OfficeMap:
    _keys(doc, "the map", _TOP_KEYS, _REQUIRED)
    if doc.get("format", 1) != 1:
        raise _Problem(f"format {doc['format']!r} is not supported (only 1)")
    name = _str(doc.get("name", source.stem if source is not None else "map"), "name")
    width, height = _int(doc["width"], "width", 3), _int(doc["height"], "height", 3)
    cell_size = doc["cell_size"]
    if isinstance(cell_size, bool) or not isinstance(cell_size, int | float) or cell_size <= 0:
        raise _Problem(f"cell_size must be a positive number of metres, not {cell_size!r}")
    grid = _Grid(width, height)

    wall = np.zeros((height, width), dtype=bool)
    walls = grid.rects(doc["walls"], "walls") if doc.get("walls") else []
    for x0, y0, x1, y1 in walls:
        wall[y0 : y1 + 1, x0 : x1 + 1] = True
    doors = grid.rects(doc["doors"], "doors") if doc.get("doors") else []
    for i, (x0, y0, x1, y1) in enumerate(doors):
        if not wall[y0 : y1 + 1, x0 : x1 + 1].all():
            raise _Problem(f"doors[{i}] {[x0, y0, x1, y1]} is not cut into a wall")
    for x0, y0, x1, y1 in doors:
        wall[y0 : y1 + 1, x0 : x1 + 1] = False
    free = ~wall
    free.setflags(write=False)

    shop = _region("shop", doc["shop"], "shop", grid, free)
    rooms_doc = doc["rooms"]
    if not isinstance(rooms_doc, Mapping) or not rooms_doc:
        raise _Problem("rooms must be a table of at least one room")
    rooms = {n: _region(n, t, f"rooms.{n}", grid, free) for n, t in rooms_doc.items()}
    if "shop" in rooms:
        raise _Problem("rooms.shop: 'shop' is reserved for the shop")
    taken: dict[Cell, str] = dict.fromkeys(shop.cells, "shop")
    for room in rooms.values():
        clash = sorted(room.cells & taken.keys())
        if clash:
            raise _Problem(f"rooms.{room.name} overlaps {taken[clash[0]]} at {list(clash[0])}")
        taken.update(dict.fromkeys(room.cells, room.name))

    areas: dict[str, frozenset[Cell]] = {}
    blocking: list[BlockingArea] = []
    bas_doc = doc.get("blocking_areas", [])
    if not isinstance(bas_doc, list):
        raise _Problem("blocking_areas must be an array of tables ([[blocking_areas]])")
    ba_keys = ("name", "rects", "walkers", "blocking_rate")
    for i, t in enumerate(bas_doc):
        where = f"blocking_areas[{i}]"
        _keys(t, where, ba_keys, ba_keys)
        ba_name = _str(t["name"], f"{where}.name")
        cells = _cells_of(grid.rects(t["rects"], f"{where}.rects"))
        _on_free(cells, free, f"blocking area {ba_name}")
        blocking.append(BlockingArea(
            name=ba_name, cells=cells, walkers=_int(t["walkers"], f"{where}.walkers"),
            blocking_rate=_prob(t["blocking_rate"], f"{where}.blocking_rate"),
        ))
        _add_area(areas, ba_name, cells)
    areas_doc = doc.get("areas", {})
    if not isinstance(areas_doc, Mapping):
        raise _Problem("areas must be a table of named areas")
    for a_name, t in areas_doc.items():
        _keys(t, f"areas.{a_name}", ("rects",), ("rects",))
        cells = _cells_of(grid.rects(t["rects"], f"areas.{a_name}.rects"))
        _on_free(cells, free, f"areas.{a_name}")
        _add_area(areas, a_name, cells)

    factors = _factors(doc.get("factors", []), areas)
    dynamics = _dynamics(doc["dynamics"], areas, factors)

    dist = bfs_distances(free, shop.anchor)
    for room in rooms.values():
        x, y = room.anchor
        if dist[y, x] < 0:
            raise _Problem(f"{room.name} (anchor {list(room.anchor)}) is unreachable from the shop")

    names = (OPEN, *areas)
    index = np.zeros((height, width), dtype=np.int16)
    for k, a_name in enumerate(names[1:], start=1):
        for x, y in areas[a_name]:
            index[y, x] = k
    index.setflags(write=False)
    return OfficeMap(
        name=name, source=source, width=width, height=height, cell_size=float(cell_size),
        free=free, shop=shop, rooms=frozen_mapping(rooms), blocking_areas=tuple(blocking),
        factors=factors, areas=frozen_mapping(areas), dynamics=dynamics,
        walls=tuple(walls), doors=tuple(doors), _area_index=index, _area_names=names,
    )


def _add_area(areas: dict[str, frozenset[Cell]], name: str, cells: frozenset[Cell]) -> None:
    if name == OPEN:
        raise _Problem(f"area name {OPEN!r} is reserved for cells in no area")
    if name in areas:
        raise _Problem(f"area {name!r} is defined twice")
    for other, other_cells in areas.items():
        clash = sorted(cells & other_cells)
        if clash:
            raise _Problem(f"area {name} overlaps area {other} at {list(clash[0])}")
    areas[name] = cells


def _factors(value: Any, areas: Mapping[str, frozenset[Cell]]) -> tuple[Factor, ...]:
    if not isinstance(value, list):
        raise _Problem("factors must be an array of tables ([[factors]])")
    out: list[Factor] = []
    for i, t in enumerate(value):
        where = f"factors[{i}]"
        _keys(t, where, ("name", "values", "affects"), ("name", "values", "affects"))
        f_name = _str(t["name"], f"{where}.name")
        values, affects = t["values"], t["affects"]
        if not isinstance(values, list) or not values or len(set(values)) != len(values):
            raise _Problem(f"{where}.values must be a non-empty list of distinct names")
        if not isinstance(affects, list):
            raise _Problem(f"{where}.affects must be a list of area names")
        for a in affects:
            if a not in areas:
                raise _Problem(f"factor {f_name} affects unknown area {a!r}")
        if any(f.name == f_name for f in out):
            raise _Problem(f"factor {f_name!r} is defined twice")
        out.append(Factor(
            name=f_name, values=tuple(_str(v, f"{where}.values") for v in values),
            affects=tuple(affects),
        ))
    return tuple(out)


def _dynamics(t: Any, areas: Mapping[str, frozenset[Cell]], factors: tuple[Factor, ...]
              ) -> TrueDynamics:
    _keys(t, "dynamics", ("success", "veer", "trap", "area_success", "effects"),
          ("success", "veer", "trap"))
    area_success = t.get("area_success", {})
    if not isinstance(area_success, Mapping):
        raise _Problem("dynamics.area_success must be a table area -> probability")
    for a, p in area_success.items():
        if a not in areas and a != OPEN:
            raise _Problem(f"dynamics.area_success names unknown area {a!r}")
        _prob(p, f"dynamics.area_success.{a}")
    by_name = {f.name: f for f in factors}
    effects_doc = t.get("effects", {})
    if not isinstance(effects_doc, Mapping):
        raise _Problem("dynamics.effects must be a table factor -> value -> area -> multiplier")
    effects: dict[str, Mapping[str, Mapping[str, float]]] = {}
    for f_name, per_value in effects_doc.items():
        if f_name not in by_name:
            raise _Problem(f"dynamics.effects names unknown factor {f_name!r}")
        factor = by_name[f_name]
        if not isinstance(per_value, Mapping):
            raise _Problem(f"dynamics.effects.{f_name} must be a table value -> area -> multiplier")
        values: dict[str, Mapping[str, float]] = {}
        for value, per_area in per_value.items():
            where = f"dynamics.effects.{f_name}.{value}"
            if value not in factor.values:
                raise _Problem(f"{where}: {value!r} is not a value of factor {f_name}")
            if not isinstance(per_area, Mapping):
                raise _Problem(f"{where} must be a table area -> multiplier")
            for a, m in per_area.items():
                if a not in factor.affects:
                    raise _Problem(f"{where}.{a}: factor {f_name} does not affect area {a!r}")
                _prob(m, f"{where}.{a}", hi=10.0)
            values[value] = frozen_mapping({a: float(m) for a, m in per_area.items()})
        effects[f_name] = frozen_mapping(values)
    return TrueDynamics(
        success=_prob(t["success"], "dynamics.success"),
        veer=_prob(t["veer"], "dynamics.veer"),
        trap=_prob(t["trap"], "dynamics.trap"),
        area_success=frozen_mapping({a: float(p) for a, p in area_success.items()}),
        effects=frozen_mapping(effects),
    )

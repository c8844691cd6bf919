"""Render a map file to PNG: walls, doors, shop, rooms (labelled), blocking areas and other areas.

Usage: ``.venv/bin/python scripts/render_map.py MAP.toml OUT.png`` (the pictures in docs/).
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Patch

from bus.errors import MapError
from sim_world.office_map import load_map

_COLOURS = {"wall": (0.15, 0.15, 0.15), "free": (1.0, 1.0, 1.0), "room": (0.86, 0.92, 1.0),
            "shop": (1.0, 0.85, 0.55), "blocking": (1.0, 0.6, 0.6), "area": (0.7, 0.9, 0.7)}


def _label(ax: object, cells: frozenset[tuple[int, int]], text: str, size: int) -> None:
    xs = [x for x, _ in cells]
    ys = [y for _, y in cells]
    tall = (max(ys) - min(ys)) > (max(xs) - min(xs))
    ax.text((min(xs) + max(xs)) / 2, (min(ys) + max(ys)) / 2, text,  # type: ignore[attr-defined]
            ha="center", va="center", fontsize=size, rotation=90 if tall else 0)


def render(map_path: Path, out: Path) -> None:
    """Draw the map cell by cell, y up, one label per room at its anchor."""
    office = load_map(map_path)
    img = np.ones((office.height, office.width, 3))
    img[~office.free] = _COLOURS["wall"]
    blocking = {b.name for b in office.blocking_areas}

    def paint(cells: frozenset[tuple[int, int]], colour: tuple[float, float, float]) -> None:
        for x, y in cells:
            img[y, x] = colour

    for room in office.rooms:
        paint(office.region(room).cells, _COLOURS["room"])
    paint(office.shop.cells, _COLOURS["shop"])
    for name, cells in office.areas.items():
        paint(cells, _COLOURS["blocking" if name in blocking else "area"])
    scale = 0.22
    fig, ax = plt.subplots(figsize=(office.width * scale, office.height * scale + 0.8))
    ax.imshow(img, origin="lower", interpolation="nearest")
    for name in (*office.rooms, "shop"):
        region = office.region(name)
        ax.plot(*region.anchor, "k.", markersize=3)
        _label(ax, region.cells, name.removeprefix("room"), 7)
    for name, cells in office.areas.items():
        _label(ax, cells, name, 6)
    ax.set_xticks(range(0, office.width, 10))
    ax.set_yticks(range(0, office.height, 10))
    ax.set_title(f"{office.name}: {office.width}x{office.height} cells of {office.cell_size} m, "
                 f"{len(office.rooms)} rooms (numbers), shop, areas", fontsize=8)
    ax.legend(handles=[Patch(color=_COLOURS[k], label=k) for k in
                       ("shop", "room", "blocking", "area", "wall")],
              loc="upper center", bbox_to_anchor=(0.5, -0.06), ncol=5, fontsize=7,
              frameon=False)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main(argv: list[str]) -> int:
    """Render argv[0] to argv[1]; bad input exits 2 with one line."""
    if len(argv) != 2:
        print("usage: render_map.py MAP.toml OUT.png", file=sys.stderr)
        return 2
    try:
        render(Path(argv[0]), Path(argv[1]))
    except MapError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

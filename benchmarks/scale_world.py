"""Generated offices for the dialog's growth curve: a corridor with R rooms, a people file.

`corridor_map(rooms)` writes a map (format of `sim_world.office_map`): a shop at the west end of
a corridor three cells wide, rooms of 5x5 cells on both sides of it, one door each, one
blocking area in the middle of the corridor (with an odd number of rooms the last north slot is
wall: an enclosed free pocket keeps `nav.mdp.value_iteration` from converging).
`people_kb(items, rooms, persons)` writes the --kb facts: the default office's items and people
first (coke, coffee, soda; john, bob), then more, each person with an office in turn.
"""

from __future__ import annotations

from pathlib import Path

ITEMS = ("coke", "coffee", "soda", "tea", "water", "juice", "milk", "apple")
PEOPLE = (
    "john", "bob", "alice", "carol", "dave", "emma", "frank", "grace", "henry", "irene",
    "jack", "kate", "liam", "mary", "nora", "oscar", "paul", "quinn", "rose", "sam",
    "tina", "victor", "wendy", "adam", "bella", "chris", "diana", "ethan", "fiona", "george",
    "hannah", "ivan", "julia", "kevin", "laura", "mike", "nina", "oliver", "peter", "rachel",
    "simon", "tom", "ursula", "vera", "walter", "xena", "yvonne", "zack", "amy", "ben",
)


def corridor_map(rooms: int, path: Path) -> Path:
    """Write a map with `rooms` rooms along one corridor; return `path`."""
    per_side = (rooms + 1) // 2
    width = 7 + 6 * per_side + 1
    height = 5 + 1 + 3 + 1 + 5 + 2          # room band, wall, corridor, wall, room band, walls
    south_wall, north_wall = 6, 10
    walls = [[0, 0, width - 1, 0], [0, height - 1, width - 1, height - 1], [0, 0, 0, height - 1],
             [width - 1, 0, width - 1, height - 1], [0, south_wall, width - 1, south_wall],
             [0, north_wall, width - 1, north_wall], [6, 0, 6, south_wall]]
    doors = [[3, south_wall, 4, south_wall]]
    lines = [f'format = 1\nname = "corridor{rooms}"\nwidth = {width}\nheight = {height}\n'
             'cell_size = 0.5\n']
    regions = ['[shop]\nrects = [[1, 1, 5, 5]]\nanchor = [3, 5]\n']
    for k in range(rooms):
        side, slot = k % 2, k // 2
        x0 = 7 + 6 * slot
        walls.append([x0 + 5, 0 if side == 0 else north_wall, x0 + 5,
                      south_wall if side == 0 else height - 1])
        if side == 0:
            rect, anchor, door = [x0, 1, x0 + 4, 5], [x0 + 2, 5], [x0 + 2, south_wall]
        else:
            rect, anchor = [x0, north_wall + 1, x0 + 4, height - 2], [x0 + 2, north_wall + 1]
            door = [x0 + 2, north_wall]
        doors.append([door[0], door[1], door[0], door[1]])
        regions.append(f"[rooms.room{k + 1}]\nrects = [{rect}]\nanchor = {anchor}\n")
    if rooms % 2:  # the last north slot has no room: wall it in, no unreachable free pocket
        x0 = 7 + 6 * (rooms // 2)
        walls.append([x0, north_wall + 1, width - 2, height - 2])
    mid = width // 2
    regions.append('[[blocking_areas]]\nname = "ba1"\n'
                   f"rects = [[{mid - 2}, {south_wall + 1}, {mid + 2}, {north_wall - 1}]]\n"
                   "walkers = 2\nblocking_rate = 0.3\n")
    regions.append("[dynamics]\nsuccess = 0.95\nveer = 0.6\ntrap = 0.1\n"
                   "area_success = { ba1 = 0.9 }\n")
    lines.append(f"walls = {walls}\ndoors = {doors}\n")
    path.write_text("".join(lines) + "\n" + "\n".join(regions), encoding="utf-8")
    return path


def people_kb(items: int, rooms: int, persons: int, path: Path) -> Path:
    """Write --kb facts adding items, rooms and people to the default office's; return `path`.

    The default office already has coke, coffee, soda, room1..room5, john (room1), bob (room2).
    """
    if items > len(ITEMS) or persons > len(PEOPLE):
        raise ValueError(f"at most {len(ITEMS)} items and {len(PEOPLE)} people")
    facts = [f"item({i})." for i in ITEMS[3:items]]
    facts += [f"room(room{r})." for r in range(6, rooms + 1)]
    for k, name in enumerate(PEOPLE[2:persons], start=2):
        facts.append(f"person({name}). office({name}, room{k % rooms + 1}).")
    path.write_text("\n".join(facts) + "\n", encoding="utf-8")
    return path

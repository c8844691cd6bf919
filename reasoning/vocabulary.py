"""The request vocabulary read out of the knowledge files, and the rules a people file must keep.

Rooms are the map's (``room(R) :- map_room(R)`` in sorts.lp), items and persons the files'.
Each broken rule is a `KnowledgeError` of one line that names the file and line where it can:
a room the map lacks, a person declared twice in the ``--kb`` files, an office for someone who
is not a person, a person with two offices, a name that cannot be spoken.
"""

from __future__ import annotations

from collections.abc import Sequence

from bus.errors import KnowledgeError
from reasoning import plingo_adapter
from sim_world.office_map import OfficeMap
from speech.phrases import unspeakable
from speech.protocols import Vocabulary


def read_vocabulary(rigid: str, user: Sequence[tuple[str, str]], office: OfficeMap
                    ) -> tuple[Vocabulary, dict[str, str]]:
    """The vocabulary (rooms in the map's order) and the offices (person -> room).

    Args:
        rigid: The rigid program: sorts.lp, the ``--kb`` files and the map's facts.
        user: The ``--kb`` files as (path, text), for naming where a problem is written.
        office: The map.

    Raises:
        KnowledgeError: A rule above is broken (one line).
    """
    origin = "knowledge base (" + ", ".join(["sorts.lp", *(p for p, _ in user)]) + ")"
    sigs = [("item", 1), ("room", 1), ("person", 1), ("office", 2)]
    found = plingo_adapter.facts(rigid, sigs, origin=origin)
    items = tuple(a[0] for a in found[("item", 1)])
    persons = tuple(a[0] for a in found[("person", 1)])
    named = {a[0] for a in found[("room", 1)]}
    map_rooms = ", ".join(office.rooms)
    unknown = sorted(named - set(office.rooms))
    if unknown:
        raise KnowledgeError(f"{origin}: room {unknown[0]} has no region on map {office.name} "
                             f"(rooms: {map_rooms})")
    rooms = tuple(r for r in office.rooms if r in named)
    for name, values in (("item", items), ("room", rooms), ("person", persons)):
        if not values:
            raise KnowledgeError(f"{origin}: no {name}/1 facts")
    _check_declared_once(user)
    offices: dict[str, str] = {}
    for person, room in found[("office", 2)]:
        problem = None
        if room not in office.rooms:
            problem = (f"office({person}, {room}) names room {room}, which map {office.name} "
                       f"lacks (rooms: {map_rooms})")
        elif person not in persons:
            problem = f"office({person}, {room}) names {person}, who is not a person/1"
        elif person in offices:
            problem = f"{person} has two offices ({offices[person]}, {room})"
        if problem is not None:  # only now find the file and line (it parses the --kb files)
            raise KnowledgeError(f"{_where(user, 'office', (person, room), origin)}: {problem}")
        offices[person] = room
    vocabulary = Vocabulary(items=items, rooms=rooms, persons=persons)
    problems = unspeakable(vocabulary)
    if problems:
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise KnowledgeError(f"{origin}: {problems[0]}{more}")
    return vocabulary, offices


def _where(user: Sequence[tuple[str, str]], name: str, args: tuple[str, ...], origin: str
           ) -> str:
    """The first ``--kb`` file and line that writes the fact, else `origin`."""
    for path, text in user:
        for found, line in plingo_adapter.declared_facts(text, name, len(args), path):
            if found == args:
                return f"{path}:{line}"
    return origin


def _check_declared_once(user: Sequence[tuple[str, str]]) -> None:
    """A person declared twice in the ``--kb`` files is an error naming both places."""
    first: dict[str, str] = {}
    for path, text in user:
        for (person,), line in plingo_adapter.declared_facts(text, "person", 1, path):
            here = f"{path}:{line}"
            if person in first:
                raise KnowledgeError(f"{here}: person {person} is declared twice "
                                     f"(first at {first[person]})")
            first[person] = here

"""A delivery request `<item, room, person>` and the fixed order of all requests."""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass


@dataclass(frozen=True, slots=True, order=True)
class Request:
    """A delivery service request: deliver `item` to `room` for `person` (KB symbols)."""

    item: str
    room: str
    person: str

    def atom(self) -> str:
        """The P-log atom naming this request, ``req(item,room,person)``."""
        return f"req({self.item},{self.room},{self.person})"

    def __str__(self) -> str:
        return f"<{self.item},{self.room},{self.person}>"


def all_requests(items: Sequence[str], rooms: Sequence[str], persons: Sequence[str]
                 ) -> list[Request]:
    """Every request, item-major then room then person (the order the dialog's states use)."""
    return [Request(i, r, p) for i, r, p in itertools.product(items, rooms, persons)]

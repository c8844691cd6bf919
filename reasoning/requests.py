"""The fixed order of all delivery requests `<item, room, person>` (the type is `bus.Request`)."""

from __future__ import annotations

import itertools
from collections.abc import Sequence

from bus.messages import Request

__all__ = ["Request", "all_requests"]


def all_requests(items: Sequence[str], rooms: Sequence[str], persons: Sequence[str]
                 ) -> list[Request]:
    """Every request, item-major then room then person (the order the dialog's states use)."""
    return [Request(i, r, p) for i, r, p in itertools.product(items, rooms, persons)]

"""Build the dialog model from a knowledge base (requests, P-log prior, T^D)."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from assistant.dialog.pomdp import DialogModel, ObservationParams, build_model
from speech.protocols import Vocabulary

FloatArray = npt.NDArray[np.float64]
SuccessFn = Callable[[str, str], float]


class RequestSource(Protocol):
    """What the dialog needs from `reasoning.kb.KnowledgeBase`."""

    vocabulary: Vocabulary
    version: int

    def requests(self) -> list[Any]:
        """Every request in the knowledge base's fixed order."""
        ...

    def request_prior(self) -> np.ndarray:
        """P over `requests()`."""
        ...


def delivery_success_matrix(requests: Sequence[Any], success: SuccessFn,
                            shop: str = "shop") -> FloatArray:
    """T^D from navigation success rates P^N (the paper's dialog-navigation connection).

    ``T^D[i, j] = P^N(shop, room_i)`` when serving j is serving request i, and
    ``P^N(shop, room_j) * P^N(room_j, shop) * P^N(shop, room_i)`` otherwise: a wrong serve means
    driving to j's room, back to the shop, and then to the right room (the second dialog is
    assumed correct, as in the paper).

    Args:
        requests: Requests with a `room` attribute or (item, room, person) tuples.
        success: P^N(start, goal) for region names ("shop", "room1", ...).
        shop: Name of the start region.

    Returns:
        [n, n] T^D.
    """
    rooms = [r[1] if isinstance(r, tuple | list) else r.room for r in requests]
    names = sorted(set(rooms))
    out_p = {g: float(success(shop, g)) for g in names}
    back_p = {g: float(success(g, shop)) for g in names}
    to = np.array([out_p[g] for g in rooms])
    round_trip = np.array([out_p[g] * back_p[g] for g in rooms])
    td = round_trip[None, :] * to[:, None]
    np.fill_diagonal(td, to)
    return np.asarray(np.clip(td, 0.0, 1.0), dtype=np.float64)


def model_from_kb(
    kb: RequestSource,
    params: ObservationParams | None = None,
    *,
    delivery_success: FloatArray | None = None,
    factors: Mapping[str, Sequence[str]] | None = None,
    **kwargs: Any,
) -> DialogModel:
    """The dialog model of the knowledge base's current version.

    T^D is, in order of preference: `delivery_success` if given; the knowledge base's own
    `delivery_success(factors)` (REASONING's Procedure 2 over learned pr-atoms); or built with
    `delivery_success_matrix` from its `navigation_success(start, goal, factors)`.

    Raises:
        KnowledgeError: the knowledge base offers no way to get T^D (and none was given).
    """
    reqs = kb.requests()
    prior = kb.request_prior()
    td = delivery_success
    if td is None and hasattr(kb, "delivery_success"):
        td = np.asarray(kb.delivery_success(factors), dtype=np.float64)
    if td is None and hasattr(kb, "navigation_success"):
        nav = kb.navigation_success
        td = delivery_success_matrix(reqs, lambda s, g: float(nav(s, g, factors)))
    if td is None:
        from bus.errors import KnowledgeError

        raise KnowledgeError("knowledge base gives no delivery success rates (T^D)")
    return build_model(reqs, prior, td, params, vocabulary=kb.vocabulary, **kwargs)

"""Build the dialog model from a knowledge base (requests, P-log prior, T^D)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from assistant.dialog.pomdp import DialogModel, ObservationParams, build_model
from reasoning.protocols import KnowledgeSource
from reasoning.types import FactorEvidence
from sim_world.map_model import SHOP

FloatArray = npt.NDArray[np.float64]
SuccessFn = Callable[[str, str], float]


def delivery_success_matrix(requests: Sequence[Any], success: SuccessFn,
                            shop: str = SHOP) -> FloatArray:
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
    kb: KnowledgeSource,
    params: ObservationParams | None = None,
    *,
    delivery_success: FloatArray | None = None,
    factors: FactorEvidence | None = None,
    **kwargs: Any,
) -> DialogModel:
    """The dialog model of the knowledge base's current version.

    T^D is `delivery_success` if given, else the knowledge base's own
    `delivery_success(factors)` (REASONING's Procedure 2 over the learned pr-atoms).
    """
    reqs = kb.requests()
    prior = kb.request_prior()
    td = (np.asarray(kb.delivery_success(factors), dtype=np.float64)
          if delivery_success is None else delivery_success)
    return build_model(reqs, prior, td, params, vocabulary=kb.vocabulary, **kwargs)

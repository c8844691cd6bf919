"""Fixtures for the dialog unit tests: a 30-request model on plain arrays (no KB needed)."""

from __future__ import annotations

import numpy as np
import pytest

from assistant.dialog.policy import DialogPolicy, compute_policy
from assistant.dialog.pomdp import DialogModel, ObservationParams, build_model

ITEMS = ("coke", "coffee", "soda")
ROOMS = ("room1", "room2", "room3", "room4", "room5")
PERSONS = ("john", "bob")
OFFICE = {"john": "room1", "bob": "room2"}


def requests() -> list[tuple[str, str, str]]:
    return [(i, r, p) for i in ITEMS for r in ROOMS for p in PERSONS]


def prior(strength: float = 0.6) -> np.ndarray:
    rest = (1 - strength) / (len(ROOMS) - 1)
    p = np.array([strength if OFFICE[pp] == r else rest for _, r, pp in requests()])
    return p / p.sum()


def td(pn: dict[str, float]) -> np.ndarray:
    reqs = requests()
    n = len(reqs)
    out = np.zeros((n, n))
    for a, (_, r, _) in enumerate(reqs):
        for b, (_, q, _) in enumerate(reqs):
            out[a, b] = pn[r] if a == b else pn[q] * pn[q] * pn[r]
    return out


PN = {"room1": 0.8, "room2": 0.75, "room3": 0.7, "room4": 0.8, "room5": 0.6}


@pytest.fixture(scope="session")
def toy_model() -> DialogModel:
    return build_model(requests(), prior(), td(PN), ObservationParams())


@pytest.fixture(scope="session")
def toy_policy(toy_model: DialogModel) -> DialogPolicy:
    return compute_policy(toy_model, np.random.default_rng(0), n_points=150, refine_points=150,
                          probe_points=0)


@pytest.fixture()
def toy_parts() -> tuple[list[tuple[str, str, str]], np.ndarray, np.ndarray]:
    return requests(), prior(), td(PN)

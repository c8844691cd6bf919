"""KRR-RL's updated model after a change of the world drives its legs as well as the outdated one.

Real parts: R-Max in the grid simulator at br 0.3, the knowledge base (plingo), Procedure 1
with the refresh rule at br 0.7, Procedure 2, and the legs driven in the true simulator at 0.7.
On the earlier experiments' office with seed 0 the refresh rule forgets ba1 and ba4 and their
re-learned moves hold a few dozen samples each, some without a trap; ruled out as P-log zeros,
those made the updated policy wait against a wall inside ba4 (legs to rooms 2-5 arrived
.07-.11 of the time against the outdated model's .68-.91).
With that fixed, room3 still fell short (.74 against .89) while the update stopped after the
session that forgot: the forgotten areas' rates came from the few drift windows that fired
(biased towards blocked), so the updated model took ba4 + ba3 + ba2 instead of the west door
and ba1; `updated_knowledge` now runs Procedure 1 again until a session forgets nothing.
"""

import numpy as np
import pytest

from experiments.dialog_world import (
    PAPER_DETOURS_MAP,
    GridLegRunner,
    _office,
    learned_knowledge,
    updated_knowledge,
)

LEGS = 400
SEED = 0


def _arrivals(room: str) -> dict[str, float]:
    office = _office(str(PAPER_DETOURS_MAP))
    world = office.with_blocking_rate(0.7)
    update = updated_knowledge(office, 0.3, 0.7, SEED)
    assert update.forgotten > 0  # the refresh rule did fire and forget on this map
    arrive = {}
    for name, knowledge in (("outdated", learned_knowledge(office, 0.3, SEED)),
                            ("updated", update.knowledge)):
        runner = GridLegRunner(world, knowledge, np.random.default_rng([SEED, 1]))
        arrive[name] = float(runner.navigate_batch("shop", room, LEGS).success.mean())
    return arrive


@pytest.mark.parametrize("room", ["room1", "room2", "room3", "room4", "room5"])
def test_updated_legs_arrive_at_least_as_often_as_the_outdated_models(room: str) -> None:
    arrive = _arrivals(room)
    # 400 legs: a standard error near .02
    assert arrive["updated"] >= arrive["outdated"] - 0.06, arrive


"""The summary-space manager beyond its profile limit: hard rooms, co-owners, offsets.

A generated building-like case (10 rooms, more than `scaled.MAX_PROFILES`, so rooms share
profiles): one hard room with a low P^N and two owners. The robot must serve once the answers
are in, and a confirmation already answered "yes" must lose its value.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from assistant.dialog import scaled
from assistant.dialog.manager import DialogManager
from assistant.dialog.pomdp import TYPED, ActionKind
from assistant.dialog.scaled_model import ScaledModel, build_scaled, request_grid
from assistant.dialog.serve_model import room_serve
from speech.protocols import Observation, ObservationKind, Vocabulary

ITEMS = ("coke", "tea")
ROOMS = tuple(f"room{k}" for k in range(1, 11))
HARD = "room10"
OWNERS = {**{f"p{k}": f"room{k}" for k in range(1, 10)}, "ann": HARD, "ben": HARD}
PERSONS = tuple(OWNERS)
PN = {r: (0.4 if r == HARD else 0.95) for r in ROOMS}


def _space() -> ScaledModel:
    vocab = Vocabulary(items=ITEMS, rooms=ROOMS, persons=PERSONS)
    # item-major, then room, then person (`build_scaled`); a person is in their office 3/5
    # of the time, elsewhere evenly
    prior = np.array([0.6 if OWNERS[p] == r else 0.4 / (len(ROOMS) - 1)
                      for _ in ITEMS for r in ROOMS for p in PERSONS])
    serve = room_serve(request_grid(vocab)[:, 1], ROOMS, lambda s, g: PN[g if g in PN else s])
    return build_scaled(vocab, prior, serve, TYPED)


@pytest.fixture(scope="module")
def policy() -> scaled.ScaledPolicy[ScaledModel]:
    space = _space()
    return scaled.solve(space, space)


def _answer(action_slot: str | None, value: str | None, kind: ActionKind,
            truth: dict[str, str]) -> Observation:
    if kind is ActionKind.ASK:
        return Observation(ObservationKind.VALUES, {action_slot or "": truth[action_slot or ""]})
    yes = truth[action_slot or ""] == value
    return Observation(ObservationKind.YES if yes else ObservationKind.NO)


def _dialog(policy: scaled.ScaledPolicy[ScaledModel], truth: dict[str, str],
            opening: dict[str, str]) -> tuple[tuple[str, str, str] | None, int, bool]:
    dm = DialogManager(policy)
    dm.start()
    action = dm.step(Observation(ObservationKind.VALUES, opening))
    while not action.is_serve:
        action = dm.step(_answer(action.slot, action.value,
                                 policy.space.actions[action.index].kind, truth))
    return action.request, dm.questions, action.truncated


def test_the_building_case_has_more_rooms_than_profiles(
        policy: scaled.ScaledPolicy[ScaledModel]) -> None:
    prof = policy.plan.profiles
    assert len(ROOMS) > scaled.MAX_PROFILES and prof.rewards.shape[0] <= scaled.MAX_PROFILES
    room = ROOMS.index(HARD)
    # the hard room is planned at its own level, not its group's
    js = np.flatnonzero(policy.space.serve.room_of == room)
    assert prof.rewards[prof.of_room[room], 0] + prof.offset[room] == pytest.approx(
        float(policy.space.serve.right[js[0]]))


@pytest.mark.parametrize("person", ["ann", "ben", "p3"])
@pytest.mark.parametrize("named", ["all", "no person"])
def test_a_room_with_two_owners_and_a_low_pn_is_served_once_the_answers_are_in(
        policy: scaled.ScaledPolicy[ScaledModel], person: str, named: str) -> None:
    truth = {"item": "tea", "room": OWNERS[person], "person": person}
    opening = dict(truth) if named == "all" else {"item": "tea", "room": OWNERS[person]}
    served, questions, truncated = _dialog(policy, truth, opening)
    assert served == ("tea", OWNERS[person], person)
    assert not truncated and questions < policy.space.max_turns


def _advantage(policy: scaled.ScaledPolicy[ScaledModel], b: np.ndarray, asked: int) -> float:
    """The best question's value over serving's (both tests of `act_batch`), at belief b."""
    space, prof = policy.space, policy.plan.profiles
    top, _ = policy.summary_of(b[None, :])
    room = space.serve.room_of[int(np.argmax(b))]
    c, shift = np.array([prof.of_room[room]]), prof.offset[room]
    q = scaled._interp(policy.plan, np.array([space.max_turns - asked]), top, c) + shift
    own = scaled.summary_serve(prof, top, c)[0] + shift
    _, exact = space.serve.best_batch(b[None, :])
    return float(q.max() - min(own, float(exact[0])))


def test_a_yes_raises_the_top_and_repeating_the_confirmation_loses_its_value(
        policy: scaled.ScaledPolicy[ScaledModel]) -> None:
    space = policy.space
    person = space.values[2].index("ann")
    confirm_ann = next(a for a, s in enumerate(space.actions)
                       if s.kind is ActionKind.CONFIRM and s.value == "ann")
    # "tea to room10": the person is ann or ben, so the robot asks before serving
    b = policy.update(space.prior, -1, Observation(ObservationKind.VALUES,
                                                   {"item": "tea", "room": HARD}))
    tops, advantages = [], []
    for asked in range(6):
        tops.append(float(b[space.value_index[:, 2] == person].sum()))
        advantages.append(_advantage(policy, b, asked))
        b = policy.update(b, confirm_ann, Observation(ObservationKind.YES))
    assert all(later > earlier or earlier > 1 - 1e-12
               for earlier, later in itertools.pairwise(tops))
    # asking is worth more than serving before the "yes", less after every "yes"
    assert advantages[0] > 0 > max(advantages[1:])

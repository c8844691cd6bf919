"""The delivery lifecycle: every transition, the legs it asks for, its outcome and reward."""

from __future__ import annotations

import numpy as np
import pytest

from assistant.delivery.lifecycle import (
    BACK_PROGRESS,
    HOME_PROGRESS,
    TO_ROOM_PROGRESS,
    Delivery,
    Leg,
    delivery_reward,
    navigation_reward,
)
from bus.messages import NavResult, NavStatus, Request, TaskOutcome, TaskState

S = TaskState
COKE2 = Request("coke", "room2", "bob")
COKE1 = Request("coke", "room1", "bob")


def arrived(cost: float = 10.0) -> NavResult:
    return NavResult(stamp=0.0, task_id="leg", success=True, steps=int(cost), cost=cost,
                     status=NavStatus.SUCCEEDED)


def failed(status: NavStatus = NavStatus.FAILED, cost: float = 7.0) -> NavResult:
    return NavResult(stamp=0.0, task_id="leg", success=False, steps=int(cost), cost=cost,
                     status=status, message="trapped by walkers")


def to_room(d: Delivery, request: Request) -> Delivery:
    """DIALOG -> SERVING -> NAVIGATING to the request's room."""
    d = d.serve(request)
    assert (d.state, d.served, d.request, d.progress) == (S.SERVING, request, request, 0.1)
    return d.depart()


def test_a_right_delivery_confirms_then_drives_home_outside_the_task() -> None:
    d = Delivery()
    assert (d.state, d.request, d.progress, d.dialogs, d.at) == (S.DIALOG, None, 0.0, 1, "shop")
    d = to_room(d, COKE2)
    assert d.state is S.NAVIGATING
    assert d.leg == Leg("shop", "room2", S.NAVIGATING, TO_ROOM_PROGRESS[0])
    assert d.progress == TO_ROOM_PROGRESS[0]
    d = d.leg_ended(arrived(12.0))
    assert (d.state, d.at, d.outcome, d.progress) == (S.CONFIRMING, "room2", None, 0.3)
    d = d.confirmed(True)
    assert (d.state, d.outcome, d.finished) == (S.RETURNING, TaskOutcome.FULFILLED, False)
    assert d.leg == Leg("room2", "shop", S.RETURNING, HOME_PROGRESS, counted=False)
    d = d.leg_ended(arrived(12.0))
    assert (d.state, d.outcome, d.finished, d.progress) == (S.DONE, TaskOutcome.FULFILLED,
                                                            True, 1.0)
    assert d.fulfilled and d.request == COKE2 and d.at == "shop"
    assert [r.cost for r in d.results] == [12.0, 12.0]
    assert d.nav_cost == 12.0  # the drive home is not the delivery's navigation task


def test_without_the_drive_home_a_confirmed_delivery_is_done_at_once() -> None:
    d = to_room(Delivery(return_home=False), COKE2).leg_ended(arrived()).confirmed(True)
    assert (d.state, d.outcome, d.nav_cost, len(d.results)) == (S.DONE, TaskOutcome.FULFILLED,
                                                                10.0, 1)


@pytest.mark.parametrize("return_home", [True, False])
def test_a_wrong_serve_goes_back_asks_again_and_redelivers(return_home: bool) -> None:
    d = to_room(Delivery(return_home=return_home), COKE1).leg_ended(arrived(5.0))
    d = d.confirmed(False)
    assert d.state is S.RETURNING and d.outcome is None
    assert d.leg == Leg("room1", "shop", S.RETURNING, BACK_PROGRESS, counted=True)
    d = d.leg_ended(arrived(5.0))
    assert (d.state, d.dialogs, d.at, d.leg, d.request) == (S.DIALOG, 2, "shop", None, None)
    d = to_room(d, COKE2)
    assert d.leg == Leg("shop", "room2", S.NAVIGATING, TO_ROOM_PROGRESS[1])
    d = d.leg_ended(arrived(9.0)).confirmed(True)
    assert d.outcome is TaskOutcome.FULFILLED and d.served == COKE2
    if return_home:
        assert d.state is S.RETURNING and not d.leg.counted  # type: ignore[union-attr]
        d = d.leg_ended(arrived(9.0))
    assert d.state is S.DONE
    assert d.nav_cost == 5.0 + 5.0 + 9.0  # the wrong room and back only cost moves


def test_a_second_wrong_delivery_ends_unfulfilled_after_the_drive_back() -> None:
    d = to_room(Delivery(), COKE1).leg_ended(arrived()).confirmed(False).leg_ended(arrived())
    d = to_room(d, COKE1).leg_ended(arrived()).confirmed(False)
    assert (d.state, d.outcome) == (S.RETURNING, TaskOutcome.NOT_FULFILLED)
    assert d.leg == Leg("room1", "shop", S.RETURNING, BACK_PROGRESS, counted=False)
    d = d.leg_ended(arrived())
    assert (d.state, d.failed_leg, d.nav_cost) == (S.FAILED, None, 30.0)
    quick = to_room(Delivery(return_home=False), COKE1).leg_ended(arrived()).confirmed(False)
    quick = to_room(quick.leg_ended(arrived()), COKE1).leg_ended(arrived()).confirmed(False)
    assert (quick.state, quick.outcome) == (S.FAILED, TaskOutcome.NOT_FULFILLED)


@pytest.mark.parametrize("status", [NavStatus.FAILED, NavStatus.TRUNCATED, NavStatus.CANCELLED])
def test_a_failed_leg_to_the_room_fails_the_delivery_and_drives_home(status: NavStatus) -> None:
    d = to_room(Delivery(), COKE2)
    leg = d.leg
    d = d.leg_ended(failed(status, cost=7.0))
    assert (d.state, d.outcome, d.failed_leg) == (S.RETURNING, TaskOutcome.NOT_FULFILLED, leg)
    assert d.leg == Leg("shop", "shop", S.RETURNING, HOME_PROGRESS, counted=False)
    assert d.at == "shop"  # the last region reached: it never got to room2
    home_failed = d.leg_ended(failed())
    assert (home_failed.state, home_failed.outcome) == (S.FAILED, TaskOutcome.NOT_FULFILLED)
    d = d.leg_ended(arrived(3.0))
    assert (d.state, d.nav_cost, len(d.results)) == (S.FAILED, 7.0, 2)
    quick = to_room(Delivery(return_home=False), COKE2).leg_ended(failed())
    assert (quick.state, quick.outcome, len(quick.results)) == (S.FAILED,
                                                                TaskOutcome.NOT_FULFILLED, 1)


def test_a_failed_drive_back_to_the_shop_ends_the_delivery_there() -> None:
    d = to_room(Delivery(), COKE1).leg_ended(arrived()).confirmed(False)
    back = d.leg
    d = d.leg_ended(failed())
    assert (d.state, d.outcome, d.failed_leg) == (S.FAILED, TaskOutcome.NOT_FULFILLED, back)


def test_a_failed_drive_home_after_a_fulfilled_delivery_leaves_it_fulfilled() -> None:
    d = to_room(Delivery(), COKE2).leg_ended(arrived()).confirmed(True).leg_ended(failed())
    assert (d.state, d.outcome) == (S.DONE, TaskOutcome.FULFILLED)


def test_an_interrupted_leg_waits_and_is_driven_again_or_counts_as_failed() -> None:
    d = to_room(Delivery(), COKE2)
    leg = d.leg
    d = d.leg_ended(failed(NavStatus.INTERRUPTED, cost=2.0))
    assert (d.state, d.leg, d.progress, d.outcome) == (S.INTERRUPTED, leg, 0.3, None)
    again = d.resumed(True)
    assert (again.state, again.leg) == (S.NAVIGATING, leg)
    again = again.leg_ended(arrived(10.0))
    assert again.state is S.CONFIRMING and [r.status for r in again.results] == [
        NavStatus.INTERRUPTED, NavStatus.SUCCEEDED]
    assert again.nav_cost == 12.0
    gave_up = d.resumed(False)
    assert (gave_up.state, gave_up.outcome, gave_up.failed_leg) == (
        S.RETURNING, TaskOutcome.NOT_FULFILLED, leg)
    home = to_room(Delivery(), COKE2).leg_ended(arrived()).confirmed(True)
    home = home.leg_ended(failed(NavStatus.INTERRUPTED))
    assert home.state is S.INTERRUPTED and home.resumed(True).state is S.RETURNING
    assert home.resumed(False).state is S.DONE


def test_input_ending_in_the_dialog_cancels_without_an_outcome() -> None:
    d = Delivery().cancel()
    assert (d.state, d.outcome, d.request, d.finished, d.progress) == (S.CANCELLED, None, None,
                                                                       True, 0.0)


@pytest.mark.parametrize("event, state", [
    (lambda d: d.depart(), "dialog"),
    (lambda d: d.leg_ended(arrived()), "dialog"),
    (lambda d: d.confirmed(True), "dialog"),
    (lambda d: d.resumed(True), "dialog"),
    (lambda d: d.serve(COKE2).serve(COKE2), "serving"),
    (lambda d: d.serve(COKE2).depart().cancel(), "navigating"),
    (lambda d: d.cancel().reward(0.0, 80.0, 80.0, 100.0), "cancelled"),  # no outcome
])
def test_an_event_the_state_does_not_expect_is_a_driver_bug(event, state) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(RuntimeError, match=f"delivery lifecycle: cannot .* in state {state}"):
        event(Delivery())


def test_scoring_needs_a_finished_delivery() -> None:
    with pytest.raises(RuntimeError, match="cannot score in state navigating"):
        to_room(Delivery(), COKE2).reward(0.0, 80.0, 80.0, 100.0)


def test_the_reward_of_each_outcome_is_the_papers_formula() -> None:
    qa = 6.5
    right = to_room(Delivery(return_home=False), COKE2).leg_ended(arrived(12.0)).confirmed(True)
    assert right.reward(qa, 80.0, 80.0, 100.0) == -6.5 + 80 + 100 - 12
    wrong = to_room(Delivery(return_home=False), COKE1).leg_ended(arrived(8.0)).confirmed(False)
    wrong = to_room(wrong.leg_ended(arrived(8.0)), COKE2).leg_ended(arrived(12.0))
    wrong = wrong.confirmed(True)
    assert wrong.reward(qa, 80.0, 80.0, 100.0) == -6.5 + 80 + 100 - 28
    lost = to_room(Delivery(return_home=False), COKE2).leg_ended(failed(cost=40.0))
    assert lost.reward(qa, 80.0, 80.0, 100.0) == -6.5 - 80 - 100 - 40
    # the runtime's drive home costs nothing in the reward
    home = to_room(Delivery(), COKE2).leg_ended(arrived(12.0)).confirmed(True)
    assert home.leg_ended(arrived(30.0)).reward(qa, 80.0, 80.0, 100.0) == -6.5 + 80 + 100 - 12


def test_the_reward_functions_broadcast_over_arrays_as_over_numbers() -> None:
    qa = np.array([6.5, 2.0, 4.0])
    fulfilled = np.array([True, False, True])
    cost = np.array([12.0, 40.0, 28.0])
    np.testing.assert_array_equal(navigation_reward(fulfilled, cost, 100.0), [88.0, -140.0, 72.0])
    batch = delivery_reward(qa, fulfilled, cost, 80.0, 70.0, 100.0)
    one = [float(delivery_reward(q, f, c, 80.0, 70.0, 100.0))
           for q, f, c in zip(qa, fulfilled, cost, strict=True)]
    np.testing.assert_array_equal(batch, one)
    np.testing.assert_array_equal(batch, [161.5, -212.0, 148.0])

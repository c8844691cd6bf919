"""The experiments' deliveries through the lifecycle, with fake leg runners."""

import numpy as np
import pytest

from assistant.delivery.lifecycle import Leg
from bus.messages import NavResult, NavStatus, Request, TaskState
from experiments.delivery import (
    NavBatch,
    deliver,
    deliver_batch,
    drive_with_truth,
    planned_legs,
)
from tests.fixtures.person import channel_person


class FakeNav:
    """Always arrives in `steps` moves, except legs listed in `fail`."""

    def __init__(self, steps=10, fail=()):
        self.steps, self.fail, self.calls = steps, set(fail), []

    def navigate(self, start, goal):
        self.calls.append((start, goal))
        ok = (start, goal) not in self.fail
        return NavResult(stamp=0.0, task_id="", success=ok, steps=self.steps,
                         cost=float(self.steps),
                         status=NavStatus.SUCCEEDED if ok else NavStatus.FAILED)

    def navigate_batch(self, start, goal, n):
        self.calls.append((start, goal, n))
        ok = (start, goal) not in self.fail
        return NavBatch(np.full(n, ok), np.full(n, self.steps), np.full(n, float(self.steps)),
                        np.zeros(n, dtype=bool))


def _served(toy_policy, seed):
    person = channel_person(("coke", "room2", "bob"), toy_policy.model,
                             np.random.default_rng(seed))
    return person


def test_correct_serve_drives_one_leg(toy_policy):
    for seed in range(30):
        nav = FakeNav()
        out = deliver(toy_policy, _served(toy_policy, seed), nav)
        if out.identified:
            break
    else:
        pytest.fail("no correctly identified delivery in 30 seeds")
    assert nav.calls == [("shop", "room2")]
    assert out.fulfilled and out.served == out.request == ("coke", "room2", "bob")
    assert [leg.status for leg in out.legs] == [NavStatus.SUCCEEDED]
    assert out.reward == pytest.approx(-out.qa_cost + 80 + 100 - 10)


def test_wrong_serve_goes_back_and_redelivers(toy_policy):
    for seed in range(200):
        nav = FakeNav()
        out = deliver(toy_policy, _served(toy_policy, seed), nav)
        if not out.identified:
            break
    else:
        pytest.skip("every simulated dialog identified the request")
    room = out.served[1]
    assert nav.calls == [("shop", room), (room, "shop"), ("shop", "room2")]
    assert out.fulfilled
    assert out.reward == pytest.approx(-out.qa_cost + 80 + 100 - 30)


def test_a_failed_leg_fails_the_delivery_and_stops(toy_policy):
    nav = FakeNav(fail={("shop", r) for r in ("room1", "room2", "room3", "room4", "room5")})
    out = deliver(toy_policy, _served(toy_policy, 0), nav)
    assert not out.fulfilled and len(out.legs) == 1
    assert out.reward == pytest.approx(-out.qa_cost - 80 - 100 - 10)


def test_batch_groups_legs_and_composes_the_reward(toy_policy):
    model = toy_policy.model
    truth = np.random.default_rng(0).choice(model.n, size=300, p=model.prior)
    nav = FakeNav(steps=5, fail={("room5", "shop")})
    b = deliver_batch(toy_policy, truth, nav, np.random.default_rng(1))
    wrong = ~b.dialog.correct
    served_room5 = np.array([model.requests[j][1] == "room5" for j in b.dialog.served])
    np.testing.assert_array_equal(b.fulfilled, ~(wrong & served_room5))
    legs = np.where(wrong & ~served_room5, 3, np.where(wrong, 2, 1))
    expected = (-b.dialog.qa_cost + np.where(b.fulfilled, 180, -180) - 5 * legs)
    np.testing.assert_allclose(b.reward, expected)
    assert all(len(c) == 3 for c in nav.calls)  # every call is a batch


def test_a_leg_is_planned_for_what_the_delivery_loses_when_it_fails(toy_policy):
    from reasoning.construction import DELIVERY_LEG

    ok = deliver(toy_policy, _served(toy_policy, 0), FakeNav())
    nav = FakeNav(fail={("shop", r) for r in ("room1", "room2", "room3", "room4", "room5")})
    failed = deliver(toy_policy, _served(toy_policy, 0), nav)
    assert ok.qa_cost == failed.qa_cost and ok.fulfilled and not failed.fulfilled
    lost = (ok.reward + 10 * len(ok.legs)) - (failed.reward + 10 * len(failed.legs))
    assert lost == pytest.approx(2 * DELIVERY_LEG.rmax)  # goal +180 against trap -180


def test_the_legs_planned_for_a_batch_are_the_lifecycles() -> None:
    coke2, coke1, coffee2 = (Request("coke", "room2", "bob"), Request("coke", "room1", "bob"),
                             Request("coffee", "room2", "bob"))
    nav, ret = TaskState.NAVIGATING, TaskState.RETURNING
    assert planned_legs(coke2, coke2) == (Leg("shop", "room2", nav, 0.3),)
    assert planned_legs(coke1, coke2) == (Leg("shop", "room1", nav, 0.3),
                                          Leg("room1", "shop", ret, 0.5),
                                          Leg("shop", "room2", nav, 0.8))
    # a wrong item to the right room is still a wrong delivery: back to the shop and again
    assert [(leg.start, leg.goal) for leg in planned_legs(coffee2, coke2)] == [
        ("shop", "room2"), ("room2", "shop"), ("shop", "room2")]


def test_a_batch_scores_every_delivery_as_the_lifecycle_does_one_by_one(toy_policy):
    model = toy_policy.model
    truth = np.random.default_rng(2).choice(model.n, size=200, p=model.prior)
    b = deliver_batch(toy_policy, truth, FakeNav(steps=3, fail={("room1", "shop")}),
                      np.random.default_rng(5))
    assert (~b.dialog.correct).any() and not b.fulfilled.all()  # both cases happened
    for i in range(truth.size):
        nav = FakeNav(steps=3, fail={("room1", "shop")})
        one = drive_with_truth(Request(*model.requests[b.dialog.served[i]]),
                               Request(*model.requests[truth[i]]),
                               lambda leg, nav=nav: nav.navigate(leg.start, leg.goal))
        assert b.fulfilled[i] == one.fulfilled
        assert b.nav_steps[i] == sum(r.steps for r in one.results)
        assert b.reward[i] == one.reward(b.dialog.qa_cost[i], model.success_reward,
                                         model.failure_penalty, 100.0)

"""Delivery lifecycle with fake navigators (unit tests of the code around navigation)."""

import numpy as np
import pytest

from experiments.delivery import NavBatch, NavOutcome, deliver, deliver_batch
from experiments.person import SimulatedPerson


class FakeNav:
    """Always arrives in `steps` moves, except legs listed in `fail`."""

    def __init__(self, steps=10, fail=()):
        self.steps, self.fail, self.calls = steps, set(fail), []

    def navigate(self, start, goal):
        self.calls.append((start, goal))
        ok = (start, goal) not in self.fail
        return NavOutcome(ok, self.steps, float(self.steps), 0.0)

    def navigate_batch(self, start, goal, n):
        self.calls.append((start, goal, n))
        ok = (start, goal) not in self.fail
        return NavBatch(np.full(n, ok), np.full(n, self.steps), np.full(n, float(self.steps)),
                        np.zeros(n))


def _served(toy_policy, seed):
    person = SimulatedPerson(("coke", "room2", "bob"), toy_policy.model,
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
    assert out.fulfilled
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

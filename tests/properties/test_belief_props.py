"""Hypothesis properties of the dialog belief update."""

from types import MappingProxyType

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from assistant.dialog.belief import OPENING, entropy, update, update_batch
from assistant.dialog.pomdp import ObservationParams, build_model
from speech.protocols import Observation, ObservationKind

ITEMS = ("coke", "coffee", "soda")
ROOMS = ("room1", "room2", "room3")
PERSONS = ("john", "bob")
REQS = [(i, r, p) for i in ITEMS for r in ROOMS for p in PERSONS]

rates = st.floats(0.05, 0.95)
unknown_rates = st.one_of(st.just(0.0), st.floats(1e-6, 0.5))
"""An unknown rate: none, or one a recogniser could have. A subnormal rate (2e-313) makes the
update's products subnormal and costs them their precision, which no channel has."""


@st.composite
def models(draw):
    params = ObservationParams(draw(rates), draw(unknown_rates), draw(rates),
                               draw(unknown_rates))
    prior = np.array(draw(st.lists(st.floats(0.01, 1.0), min_size=18, max_size=18)))
    return build_model(REQS, prior, np.full((18, 18), 0.7), params)


@st.composite
def beliefs(draw):
    w = np.array(draw(st.lists(st.floats(0.0, 1.0), min_size=18, max_size=18)))
    w[draw(st.integers(0, 17))] += 1e-3
    return w / w.sum()


@settings(max_examples=60, deadline=None)
@given(models(), beliefs(), st.data())
def test_update_stays_normalised_and_non_negative(model, b, data):
    a = data.draw(st.integers(0, len(model.actions) - 1))
    o = data.draw(st.sampled_from(np.flatnonzero(model.obs_mask[a]).tolist()))
    post = update(b, a, o, model)
    assert np.all(post >= 0)
    assert abs(post.sum() - 1) < 1e-9
    assert np.all(post[b == 0] == 0)  # no mass appears from nothing


@settings(max_examples=60, deadline=None)
@given(models(), beliefs(), st.data())
def test_unknown_with_constant_likelihood_is_a_no_op(model, b, data):
    a = data.draw(st.integers(0, len(model.actions) - 1))
    assert np.ptp(model.obs_prob[a, :, model.unknown]) == 0  # O(unknown|s) is constant
    np.testing.assert_allclose(update(b, a, model.unknown, model), b, atol=1e-12)
    np.testing.assert_allclose(update(b, a, Observation.unknown(), model), b, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(models(), beliefs(), st.sampled_from(ITEMS), st.sampled_from(ROOMS))
def test_opening_equals_two_general_answers(model, b, item, room):
    both = update(b, OPENING, Observation(ObservationKind.VALUES,
                                          MappingProxyType({"item": item, "room": room})), model)
    seq = update(update(b, 0, model.value_obs("item", item), model), 1,
                 model.value_obs("room", room), model)
    np.testing.assert_allclose(both, seq, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(models(), st.lists(beliefs(), min_size=1, max_size=5), st.data())
def test_batch_update_equals_single_updates(model, bs, data):
    a = data.draw(st.integers(0, 2))
    o = model.value_obs(("item", "room", "person")[a], "room2" if a == 1 else "bob"
                        if a == 2 else "soda")
    b = np.array(bs)
    lik = np.broadcast_to(model.obs_prob[a, :, o], b.shape)
    np.testing.assert_allclose(update_batch(b, lik), [update(x, a, o, model) for x in bs])


@settings(max_examples=40, deadline=None)
@given(models(), st.sampled_from(ITEMS), st.integers(1, 6))
def test_consistent_true_answers_do_not_increase_entropy_of_the_item(model, item, times):
    # hearing the same item again and again concentrates the item marginal on it
    b = np.full(18, 1 / 18)
    o = model.value_obs("item", item)
    if model.params.value_accuracy <= 1 / 3:
        return  # a channel no better than chance carries no evidence for the heard value
    prev = entropy(b)
    for _ in range(times):
        b = update(b, 0, o, model)
        assert entropy(b) <= prev + 1e-9
        prev = entropy(b)

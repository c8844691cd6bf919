from types import MappingProxyType

import numpy as np
import pytest

from assistant.dialog.belief import OPENING, entropy, marginals, summary, update, update_batch
from speech.protocols import Observation, ObservationKind


def _values(**slots):
    return Observation(ObservationKind.VALUES, MappingProxyType(slots))


def test_update_is_bayes_rule(toy_model):
    m = toy_model
    b = m.prior
    o = m.value_obs("item", "coke")
    post = update(b, 0, o, m)
    expected = m.obs_prob[0, :, o] * b
    np.testing.assert_allclose(post, expected / expected.sum())
    assert post is not b


def test_speech_observation_matches_index_observation(toy_model):
    m = toy_model
    a = 0
    np.testing.assert_allclose(update(m.prior, a, _values(item="coke"), m),
                               update(m.prior, a, m.value_obs("item", "coke"), m))
    confirm = m.actions.index(next(s for s in m.actions if s.value == "room3"))
    np.testing.assert_allclose(update(m.prior, confirm, Observation(ObservationKind.YES), m),
                               update(m.prior, confirm, m.yes, m))


def test_unknown_leaves_the_belief_unchanged(toy_model):
    m = toy_model
    b = np.random.default_rng(0).dirichlet(np.ones(m.n))
    for a in (0, 1, 2, 5, m.serve_index(3)):
        np.testing.assert_allclose(update(b, a, Observation.unknown(), m), b)
    np.testing.assert_allclose(update(b, OPENING, Observation.unknown(), m), b)


def test_opening_sentence_updates_every_heard_slot(toy_model):
    m = toy_model
    post = update(m.prior, OPENING, _values(item="coke", room="room2", person="bob"), m)
    assert m.requests[int(np.argmax(post))] == ("coke", "room2", "bob")
    partial = update(m.prior, OPENING, _values(item="soda"), m)
    marg = marginals(partial, m)
    assert max(marg["item"], key=marg["item"].get) == "soda"
    # the room marginal only carries the prior
    np.testing.assert_allclose(list(marginals(partial, m)["room"].values()),
                               list(marginals(m.prior, m)["room"].values()))


def test_correction_after_confirmation_counts_as_the_heard_value(toy_model):
    m = toy_model
    confirm = m.actions.index(next(s for s in m.actions if s.value == "coke"))
    post = update(m.prior, confirm, _values(item="coffee"), m)
    marg = marginals(post, m)["item"]
    assert marg["coffee"] > marg["coke"]


def test_impossible_observation_keeps_the_belief():
    b = np.array([1.0, 0.0])
    out = update_batch(b[None, :], np.array([[0.0, 1.0]]))
    np.testing.assert_allclose(out[0], b)


def test_summary(toy_model):
    m = toy_model
    s = summary(m.prior, m, turn=2, k=3)
    assert s.turn == 2 and len(s.top) == 3
    assert s.top[0][1] == pytest.approx(m.prior.max())
    assert sum(s.marginals["item"].values()) == pytest.approx(1.0)
    assert s.entropy == pytest.approx(entropy(m.prior))
    d = s.to_dict()
    assert set(d) == {"turn", "marginals", "top", "entropy"}
    assert d["top"][0].keys() == {"item", "room", "person", "p"}
    # marginals are uniform for item, the joint is not (P-log's office preference)
    assert np.allclose(list(s.marginals["item"].values()), 1 / 3)
    assert entropy(np.full(30, 1 / 30)) == pytest.approx(np.log2(30))

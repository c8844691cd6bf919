import numpy as np
import pytest

from assistant.dialog.kb_model import delivery_success_matrix, model_from_kb
from speech.protocols import Vocabulary

REQS = [("coke", "room1", "john"), ("coke", "room2", "john"), ("soda", "room2", "bob")]
P = {("shop", "room1"): 0.9, ("room1", "shop"): 0.8, ("shop", "room2"): 0.5,
     ("room2", "shop"): 0.6}


def test_delivery_success_is_the_papers_formula():
    td = delivery_success_matrix(REQS, lambda s, g: P[(s, g)])
    assert td[0, 0] == pytest.approx(0.9)                # aligned: one navigation
    assert td[0, 1] == pytest.approx(0.5 * 0.6 * 0.9)    # to room2, back, then room1
    assert td[1, 2] == pytest.approx(0.5 * 0.6 * 0.5)    # same room, wrong item: 3 legs
    assert td[2, 0] == pytest.approx(0.9 * 0.8 * 0.5)


class FakeKB:
    """Enough of a `reasoning.protocols.KnowledgeSource` for the dialog model."""

    vocabulary = Vocabulary(("coke", "soda"), ("room1", "room2"), ("john", "bob"))
    version = 3

    def __init__(self):
        self.asked = []

    def requests(self):
        return REQS

    def request_prior(self):
        return np.array([0.5, 0.25, 0.25])

    def delivery_success(self, factors=None):
        self.asked.append(factors)
        return delivery_success_matrix(REQS, lambda s, g: P[(s, g)])


def test_model_from_kb_takes_the_kbs_td_under_the_given_factors():
    kb = FakeKB()
    m = model_from_kb(kb, factors={"time": ["morning"]})
    assert m.td[0, 1] == pytest.approx(0.5 * 0.6 * 0.9)
    assert kb.asked == [{"time": ["morning"]}]
    assert m.values == (("coke", "soda"), ("room1", "room2"), ("john", "bob"))


def test_a_given_td_wins_over_the_kbs():
    kb = FakeKB()
    given = np.eye(3)
    assert np.allclose(model_from_kb(kb, delivery_success=given).td, given)
    assert kb.asked == []

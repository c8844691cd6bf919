import numpy as np

from assistant.dialog.actions import DialogActionKind, confirm_text, serve_text
from assistant.dialog.manager import DialogManager
from assistant.dialog.policy import DialogPolicy
from speech.protocols import Observation, PromptKind
from tests.fixtures.person import channel_person


def test_a_dialog_runs_to_a_serve(toy_policy):
    dm = DialogManager(toy_policy)
    person = channel_person(("coke", "room2", "bob"), toy_policy.model, np.random.default_rng(1))
    a = dm.start()
    assert a.kind is DialogActionKind.REQUEST and a.text == "How can I help you?"
    assert a.expectation.kind is PromptKind.REQUEST
    while not a.is_serve:
        a = dm.step(person.answer(a.expectation))
        s = dm.summary()
        assert abs(sum(s.marginals["room"].values()) - 1) < 1e-9
    assert a.request in toy_policy.model.requests
    assert a.expectation is None
    assert dm.done and dm.turn == len(dm.history) >= 1


def test_unknown_answers_force_a_serve_after_max_turns(toy_policy):
    dm = DialogManager(toy_policy)
    a = dm.start()
    steps = 0
    while not a.is_serve:
        a = dm.step(Observation.unknown())
        steps += 1
    # the policy may serve early on an uninformative dialog; it never asks more than 20
    assert dm.questions <= toy_policy.model.max_turns
    np.testing.assert_allclose(dm.belief, toy_policy.model.prior)
    assert steps == dm.questions + 1


def test_truncation_serves_the_most_likely_request(toy_policy):
    model = toy_policy.model
    forced = DialogPolicy(model, toy_policy.alpha, toy_policy.result)
    idx, truncated = forced.act(model.prior, model.max_turns)
    assert truncated
    assert idx == model.serve_index(int(np.argmax(model.prior)))


def test_wording():
    assert confirm_text("item", "coke") == "Should I deliver a coke?"
    assert confirm_text("room", "room2") == "Should I deliver it to room two?"
    assert confirm_text("person", "bob") == "Is this delivery for Bob?"
    assert serve_text(("coke", "room2", "bob")) == "I will deliver a coke to room two for Bob."

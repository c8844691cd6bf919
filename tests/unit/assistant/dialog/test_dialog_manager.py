import numpy as np

from assistant.dialog.actions import DialogActionKind, confirm_text, serve_text
from assistant.dialog.manager import DialogManager
from assistant.dialog.policy import DialogPolicy
from speech.protocols import Observation, ObservationKind, PromptKind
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


class _ConfirmsBob:
    """A policy that confirms the person "bob" once, then serves the likeliest request."""

    def __init__(self, policy: DialogPolicy) -> None:
        self.model = policy.model
        self._policy = policy
        self.bob = next(i for i, s in enumerate(self.model.actions)
                        if s.kind.name == "CONFIRM" and s.slot == "person" and s.value == "bob")

    def act(self, b, questions_asked):  # type: ignore[no-untyped-def]
        if questions_asked == 0:
            return self.bob, False
        return self.model.serve_index(int(np.argmax(b))), False

    def update(self, b, action, obs):  # type: ignore[no-untyped-def]
        return self._policy.update(b, action, obs)


def test_a_two_valued_slot_is_confirmed_by_naming_the_likelier_value(toy_policy):
    policy = _ConfirmsBob(toy_policy)
    heard_john = Observation(ObservationKind.VALUES, {"person": "john"}, 0.99)
    for name_likelier, asked in ((True, "john"), (False, "bob")):
        dm = DialogManager(policy, name_likelier=name_likelier)  # type: ignore[arg-type]
        dm.start()
        question = dm.step(heard_john)
        assert question.kind is DialogActionKind.CONFIRM and question.value == asked
        assert question.text == confirm_text("person", asked)
        served = dm.step(Observation(ObservationKind.YES if asked == "john"
                                     else ObservationKind.NO))
        assert served.request is not None and served.request[2] == "john"
    dm = DialogManager(policy)  # type: ignore[arg-type]
    dm.start()
    assert dm.step(Observation(ObservationKind.VALUES, {"person": "bob"}, 0.99)).value == "bob"

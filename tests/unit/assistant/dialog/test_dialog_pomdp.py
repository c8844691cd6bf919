import numpy as np
import pytest

from assistant.dialog.pomdp import ActionKind, ObservationParams, build_model
from bus.errors import BadInputError


def test_shapes_and_action_layout(toy_model):
    m = toy_model
    assert m.n == 30
    kinds = [a.kind for a in m.actions]
    assert kinds[:3] == [ActionKind.ASK] * 3
    assert kinds.count(ActionKind.CONFIRM) == 3 + 5 + 2
    assert kinds.count(ActionKind.SERVE) == 30
    assert m.obs_prob.shape == (len(m.actions), 30, len(m.observations))
    assert m.observations[-3:] == ("yes", "no", "unknown")
    assert m.pomdp.transition.shape == (len(m.actions), 32, 32)


def test_observation_rows_are_distributions_on_their_mask(toy_model):
    m = toy_model
    sums = m.obs_prob.sum(axis=2)
    np.testing.assert_allclose(sums, 1.0)
    outside = m.obs_prob * ~m.obs_mask[:, None, :]
    assert outside.max() == 0.0


def test_general_question_channel(toy_model):
    m = toy_model
    p = m.params
    s = m.requests.index(("coke", "room2", "bob"))
    row = m.obs_prob[0, s]
    right = (1 - p.value_unknown) * p.value_accuracy
    assert row[m.value_obs("item", "coke")] == pytest.approx(right)
    assert row[m.unknown] == pytest.approx(p.value_unknown)
    conf = m.actions.index(next(a for a in m.actions if a.value == "room2"))
    assert m.obs_prob[conf, s, m.yes] == pytest.approx((1 - p.confirm_unknown) * p.confirm_accuracy)


def test_serve_reward_uses_delivery_success(toy_model):
    m = toy_model
    j = 7
    a = m.serve_index(j)
    np.testing.assert_allclose(m.reward[a], 80 * m.td[:, j] - 80 * (1 - m.td[:, j]))
    assert m.reward[0, 0] == -2.0
    assert m.reward[3, 0] == -1.5
    # serving moves to success/failure with T^D
    np.testing.assert_allclose(m.pomdp.transition[a, :30, 30], m.td[:, j])


def test_far_misidentification_costs_more(toy_model):
    m = toy_model
    s = m.requests.index(("coke", "room1", "john"))
    near = m.requests.index(("coke", "room4", "john"))
    far = m.requests.index(("coke", "room5", "john"))
    assert m.reward[m.serve_index(far), s] < m.reward[m.serve_index(near), s]


def test_new_person_changes_the_states_without_code(toy_parts):
    reqs, _, _ = toy_parts
    extra = reqs + [(i, r, "dana") for i in ("coke", "coffee", "soda")
                    for r in ("room1", "room2", "room3", "room4", "room5")]
    p = np.ones(len(extra))
    m = build_model(extra, p, np.full((45, 45), 0.5))
    assert m.n == 45
    assert m.values[2] == ("john", "bob", "dana")


def test_bad_input_is_one_line_error(toy_parts):
    reqs, pr, t = toy_parts
    with pytest.raises(BadInputError, match="prior must be 30"):
        build_model(reqs, pr[:5], t)
    with pytest.raises(BadInputError, match="delivery_success"):
        build_model(reqs, pr, t * 2)
    with pytest.raises(BadInputError, match="value_accuracy"):
        ObservationParams(value_accuracy=1.5)


def test_calibrate_from_counts():
    p = ObservationParams.calibrate((79, 19, 9), (89, 9, 4), prior_weight=1)
    assert p.value_accuracy == pytest.approx(80 / 100)
    assert p.confirm_accuracy == pytest.approx(90 / 100)
    assert p.value_unknown == pytest.approx(10 / 110)

"""`chat --dialog scaled` on a generated 50-people knowledge base (real plingo, real solver)."""

import io
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from assistant.cli import main
from reasoning.kb import KnowledgeBase
from sim_world.office_map import load_map

PEOPLE = ("alice", "carol", "dave", "emma", "frank", "grace", "henry", "irene", "jack", "kate",
          "liam", "mary", "nora", "oscar", "paul", "quinn", "rose", "sam", "tina", "victor",
          "wendy", "adam", "bella", "chris", "diana", "ethan", "fiona", "george", "hannah",
          "ivan", "julia", "kevin", "laura", "mike", "nina", "oliver", "peter", "rachel",
          "simon", "tom", "ursula", "vera", "walter", "xena", "yvonne", "zack", "amy", "ben")


def _people(path: Path) -> Path:
    """48 more people (50 with john and bob), offices in turn over the office's five rooms."""
    lines = [f"person({p}). office({p}, room{k % 5 + 1})." for k, p in enumerate(PEOPLE)]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def test_chat_scaled_serves_a_typed_request_for_one_of_50_people(monkeypatch, capsys,
                                                                 tmp_path):
    kb = _people(tmp_path / "people.lp")
    # yvonne's office is room5: her own office, likely under request.lp's prior
    monkeypatch.setattr(sys, "stdin", io.StringIO("a coffee for yvonne to room five\n"
                                                  + "yes\n" * 25))
    assert main(["chat", "--dialog", "scaled", "--kb", str(kb), "--json", "--once",
                 "--state-dir", str(tmp_path / "state")]) == 0
    events = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert events[0]["event"] == "start"
    assert events[0]["dialog"] == "scaled" and events[0]["requests"] == 3 * 5 * 50
    served = events[-1]
    assert served["event"] == "serve"
    assert served["request"] == {"item": "coffee", "room": "room5", "person": "yvonne"}


def test_auto_picks_scaled_above_the_limit(monkeypatch, capsys, tmp_path):
    kb = _people(tmp_path / "people.lp")
    monkeypatch.setattr(sys, "stdin", io.StringIO(""))
    assert main(["chat", "--kb", str(kb), "--json", "--state-dir", str(tmp_path / "s")]) == 0
    start = json.loads(capsys.readouterr().out.splitlines()[0])
    assert start["dialog"] == "scaled"


def test_the_factored_prior_is_the_joint_prior(tmp_path):
    office = load_map(None)
    kb = KnowledgeBase.load(office, [_people(tmp_path / "people.lp")])
    np.testing.assert_allclose(kb.request_prior_factored(), kb.request_prior(), atol=1e-12)


def test_a_rule_on_the_item_falls_back_to_the_joint_query(tmp_path):
    extra = tmp_path / "likes.lp"
    extra.write_text("&pr { curr_item(coffee) } = \"1/2\" :- curr_person(bob).\n",
                     encoding="utf-8")
    kb = KnowledgeBase.load(load_map(None), [extra])
    joint = kb.request_prior()
    np.testing.assert_allclose(kb.request_prior_factored(), joint, atol=1e-12)
    items = np.array([r.item for r in kb.requests()])
    persons = np.array([r.person for r in kb.requests()])
    bob_coffee = joint[(items == "coffee") & (persons == "bob")].sum()
    assert bob_coffee / joint[persons == "bob"].sum() > 0.45    # the rule is in the prior


def test_the_runtime_solves_the_scaled_policy_with_the_flat_models_rewards(tmp_path):
    from assistant.dialog.pomdp import TYPED
    from assistant.dialog.scaled import ScaledPolicy
    from assistant.runtime.wiring import dialog_model, runtime_policy, scaled_dialog_model
    from assistant.settings import DialogKind

    office = load_map(None)
    kb = KnowledgeBase.load(office)
    policy = runtime_policy(kb, office, TYPED, 0, dialog=DialogKind.SCALED)
    assert isinstance(policy, ScaledPolicy)
    flat = dialog_model(kb, office, TYPED)      # the same knowledge, [n, n] arrays
    space = scaled_dialog_model(kb, office, TYPED)
    serve = flat.reward[flat.serve_index(0):]     # [j, i]
    np.testing.assert_allclose(space.serve.right, serve.diagonal(), rtol=1e-9, atol=1e-9)
    b = np.random.default_rng(0).dirichlet(np.ones(flat.n))
    for j in (0, 11, 29):
        assert space.serve.expected(b, j) == pytest.approx(serve[j] @ b)

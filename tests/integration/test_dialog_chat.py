"""`krr-assistant chat` with the real knowledge base (plingo), the text recogniser and solver."""

import io
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from assistant.cli import main


def _chat(monkeypatch, capsys, text: str, *args: str, state: Path) -> str:
    monkeypatch.setattr(sys, "stdin", io.StringIO(text))
    assert main(["chat", "--state-dir", str(state), "--points", "80", *args]) == 0
    return capsys.readouterr().out


def test_a_typed_request_is_served(monkeypatch, capsys, tmp_path):
    answers = "a coke for bob to office two\n" + "yes\n" * 25
    out = _chat(monkeypatch, capsys, answers, "--once", state=tmp_path)
    assert "robot: How can I help you?" in out
    assert "robot: I will deliver" in out
    assert out.rstrip().splitlines()[-1].startswith("robot: I will deliver a coke to room two")


def test_unknown_words_empty_lines_and_eof_never_crash(monkeypatch, capsys, tmp_path):
    text = "\n\nxyzzy plugh\n   \na coke for dana\n\x00\x01 binary junk\nyes no yes\n"
    out = _chat(monkeypatch, capsys, text, "--verbose", state=tmp_path)
    assert "heard: " not in out  # verbose shows the belief instead
    assert "belief after turn 1" in out
    # each slot's most likely value with the monitor's bar, 20 glyphs wide
    assert re.search(r"^    item   \S+ \d\.\d\d [█·]{20}  \|", out, re.MULTILINE)
    assert out.rstrip().endswith("bye")


def test_json_lines(monkeypatch, capsys, tmp_path):
    out = _chat(monkeypatch, capsys, "soda for john to room one\n", "--json", "--once",
                state=tmp_path)
    events = [json.loads(line) for line in out.splitlines()]
    assert events[0]["event"] == "start" and events[0]["requests"] == 30
    heard = next(e for e in events if e["event"] == "heard")
    assert heard["slots"] == {"item": "soda", "person": "john", "room": "room1"}
    assert set(heard["belief"]) == {"turn", "marginals", "top", "entropy"}


def test_bad_option_is_exit_2(monkeypatch, capsys, tmp_path):
    monkeypatch.setattr(sys, "stdin", io.StringIO(""))
    assert main(["chat", "--accuracy", "3", "--state-dir", str(tmp_path)]) == 2
    assert "--accuracy" in capsys.readouterr().err


def test_subprocess_conversation(tmp_path):
    exe = Path(sys.executable).with_name("krr-assistant")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "assistant.cli"]
    proc = subprocess.run(
        [*cmd, "chat", "--state-dir", str(tmp_path), "--seed", "1", "--points", "80"],
        input="i would like a coffee for bob to office two\nno\ncoffee\nyes\nyes\n",
        capture_output=True, text=True, timeout=120, check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert "robot: How can I help you?" in proc.stdout
    assert proc.stdout.rstrip().endswith("bye")
    assert "Traceback" not in proc.stderr




@pytest.mark.parametrize(("dialog", "before"), [("flat", "xyzzy\n"),
                                                ("scaled", "xyzzy\nno\n")])
def test_a_whole_request_answers_a_general_question(monkeypatch, capsys, tmp_path, dialog,
                                                    before):
    # after a line not understood (and, for the scaled policy, a "no" to its first guess of
    # the person) the robot asks a general question; the whole request answers every slot
    whole = "a coffee for john to office four"
    out = _chat(monkeypatch, capsys, before + whole + "\n" + "yes\n" * 10, "--json", "--once",
                "--dialog", dialog, state=tmp_path)
    events = [json.loads(line) for line in out.splitlines()]
    asks = [i for i, e in enumerate(events) if e["event"] == "robot" and e["action"] == "ask"]
    assert asks, "the robot asked no general question"
    answer = next(e for e in events[asks[0]:] if e["event"] == "heard")
    assert answer["text"] == whole
    truth = {"item": "coffee", "room": "room4", "person": "john"}
    assert answer["slots"] == truth
    for slot, value in truth.items():
        marginal = answer["belief"]["marginals"][slot]
        assert max(marginal, key=marginal.get) == value and marginal[value] > 0.9
    serve = next(e for e in events if e["event"] == "serve")
    assert serve["request"] == truth

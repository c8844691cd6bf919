"""`chat --dialog scaled` on the building serves the hard rooms (issue 16's regression).

Real plingo, the real summary-space solver and learned navigation knowledge (a short `learn`
on `sim_world/maps/building.toml`). Rooms 12, 20 and 23 have two owners each, room 30 one;
their P^N is low and beyond `scaled.MAX_PROFILES` rooms they share serve profiles with others.
One `chat` session serves a request for each, its owner answering every question truthfully.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import sim_world
from reasoning.kb import KnowledgeBase
from sim_world.office_map import load_map
from tests.fixtures.person import TypedPerson

ROOT = Path(__file__).resolve().parents[2]
BUILDING = Path(sim_world.__file__).resolve().parent / "maps" / "building.toml"
PEOPLE = ROOT / "examples" / "building-people.lp"

REQUESTS = [("coffee", "room12", "emma"), ("tea", "room20", "uma"),
            ("soda", "room23", "kai"), ("coffee", "room30", "mohammed")]


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "assistant.cli", *args]


@pytest.mark.timeout(600)
def test_each_hard_building_room_is_served_with_its_owner(tmp_path: Path) -> None:
    state = tmp_path / "state"
    subprocess.run(_cli("learn", "--map", str(BUILDING), "--episodes", "300",
                        "--state-dir", str(state)), check=True, capture_output=True, timeout=300)
    vocabulary = KnowledgeBase.load(load_map(BUILDING), [PEOPLE]).vocabulary
    chat = subprocess.Popen(_cli("chat", "--map", str(BUILDING), "--kb", str(PEOPLE), "--dialog",
                                 "scaled", "--json", "--state-dir", str(state)),
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    assert chat.stdin is not None and chat.stdout is not None
    served = []
    try:
        start = json.loads(chat.stdout.readline())
        assert start["event"] == "start" and start["dialog"] == "scaled", start
        assert "learned" in start["note"], start
        for truth in REQUESTS:
            person = TypedPerson(truth, vocabulary)
            first = json.loads(chat.stdout.readline())
            assert first["event"] == "robot", first
            chat.stdin.write(person.request() + "\n")
            chat.stdin.flush()
            while True:
                event = json.loads(chat.stdout.readline())
                if event["event"] == "serve":
                    served.append(event)
                    break
                if event["event"] == "robot":
                    chat.stdin.write(person.reply(event["text"]) + "\n")
                    chat.stdin.flush()
    finally:
        chat.stdin.close()
        chat.wait(timeout=60)
    assert chat.returncode == 0
    for truth, event in zip(REQUESTS, served, strict=True):
        assert tuple(event["request"].values()) == truth, event
        assert not event["truncated"], event

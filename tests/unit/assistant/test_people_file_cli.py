"""A bad people file exits 2 with one line naming the problem, for every command that reads it."""

from __future__ import annotations

from pathlib import Path

import pytest

import sim_world
from assistant.cli import main

BUILDING = str(Path(sim_world.__file__).resolve().parent / "maps" / "building.toml")
BAD = {
    "unknown room": ("person(dana).\noffice(dana, room99).\n",
                     "people.lp:2: office(dana, room99) names room room99, which map building "
                     "lacks"),
    "person twice": ("person(dana).\nperson(eve; dana).\n",
                     "people.lp:2: person dana is declared twice"),
    "unspeakable": ('person(dana; "?!").\n', 'person "?!" cannot be spoken'),
}


def _argv(command: str, kb: Path, tmp_path: Path) -> list[str]:
    common = ["--map", BUILDING, "--kb", str(kb), "--state-dir", str(tmp_path / "state")]
    if command == "speech-eval":
        return ["speech-eval", str(tmp_path / "wavs"), "--make-recordings", *common]
    if command == "run":
        return ["run", "--sim", "grid", "--no-learn", "--tts", "none", *common]
    if command == "learn":
        return ["learn", "--episodes", "1", *common]
    return [command, "--once", *common]


@pytest.mark.parametrize("command", ["chat", "run", "learn", "speech-eval"])
@pytest.mark.parametrize("problem", sorted(BAD))
def test_a_bad_people_file_is_one_line_and_exit_2(command: str, problem: str, tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    text, says = BAD[problem]
    kb = tmp_path / "people.lp"
    kb.write_text(text)
    assert main(_argv(command, kb, tmp_path)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert says in err[0]
    assert not (tmp_path / "wavs").exists()  # nothing was made before the check

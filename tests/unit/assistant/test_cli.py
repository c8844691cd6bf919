import dataclasses
from pathlib import Path

import pytest

from assistant.cli import main


def test_help_lists_commands(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    assert "bench" in capsys.readouterr().out


def test_unknown_experiment_is_one_line_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "no-such-experiment"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "unknown experiment 'no-such-experiment'" in err[0]


@pytest.mark.parametrize(("argv", "says"), [
    (["bench", "navigation", "--trap", "0.1"], "--trap applies to table1, table2, cdf, trial"),
    (["bench", "table1", "--trap", "1.5"], "--trap must be a share in [0, 1], not 1.5"),
])
def test_bad_trap_is_one_line_exit_2(argv: list[str], says: str,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert says in err and len(err.splitlines()) == 1


def test_trap_overrides_only_the_maps_trap_share() -> None:
    from experiments import dialog_world as dw
    from experiments.common import BenchContext

    class Settings:
        map_path = None

    base = dw.office_of(BenchContext(settings=Settings(), trials=1, out_dir=Path("."),  # type: ignore[arg-type]
                                     progress=False))
    tuned = dw.office_of(BenchContext(settings=Settings(), trials=1, out_dir=Path("."),  # type: ignore[arg-type]
                                      progress=False, trap=0.1))
    assert (base.dynamics.trap, tuned.dynamics.trap) == (0.02, 0.1)
    assert tuned.dynamics == dataclasses.replace(base.dynamics, trap=0.1)
    assert (tuned.name, tuned.blocking_areas, tuned.rooms) == (base.name, base.blocking_areas,
                                                               base.rooms)


@pytest.mark.parametrize(("content", "says"), [
    (None, "no such file"),
    ('{"schema": "krr.calibration/1"', "not JSON"),
    ('{"schema": "krr.calibration/1", "asr": "x", "files": 1, "vocabulary": {}, "cells": {}}',
     "malformed"),
])
def test_a_bad_calibration_is_one_line_exit_2(tmp_path: Path, content: str | None, says: str,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    cal = tmp_path / "cal.json"
    if content is not None:
        cal.write_text(content)
    argv = ["run", "--audio", str(tmp_path), "--asr", "text", "--sim", "grid", "--no-learn",
            "--state-dir", str(tmp_path / "state"), "--calibration", str(cal)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert says in err and len(err.splitlines()) == 1, err


def test_a_closed_pipe_ends_quietly(monkeypatch: pytest.MonkeyPatch,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    import types

    import assistant.cli as cli

    def reader_gone(args: object) -> int:
        raise BrokenPipeError

    def add_parser(sub):  # type: ignore[no-untyped-def]
        sub.add_parser("spew").set_defaults(func=reader_gone)

    spew = types.SimpleNamespace(add_parser=add_parser)
    monkeypatch.setattr(cli, "command_modules", lambda: [spew])
    assert main(["spew"]) == 141
    assert capsys.readouterr().err == ""

"""Settings are validated once, in their models: enums for choices, one line for bad values."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pytest

from assistant.cli import build_parser, command_modules, main
from assistant.commands.chat import ChatSettings
from assistant.commands.learn import LearnSettings
from assistant.commands.monitor import MonitorSettings
from assistant.commands.sim import SimSettings
from assistant.runtime.settings import Asr, InputMode, RunSettings, SimKind, Tts
from assistant.seeds import Streams
from bus.errors import BadInputError

PARSER = build_parser(command_modules())


def _args(*argv: str) -> argparse.Namespace:
    return PARSER.parse_args(list(argv))


def test_run_settings_are_typed() -> None:
    s = RunSettings.from_args(_args("run", "--audio", "rec", "--asr", "vosk", "--tts", "none",
                                    "--sim", "grid", "--truth", "item=coke,room=room2,person=bob",
                                    "--seed", "4"))
    assert (s.input, s.asr, s.tts, s.sim) == (InputMode.AUDIO, Asr.VOSK, Tts.NONE, SimKind.GRID)
    assert s.audio_dir == Path("rec") and s.truth == ("coke", "room2", "bob")
    assert s.common.seed == 4 and not s.input.typed
    assert RunSettings.from_args(_args("run")).input is InputMode.TEXT
    assert RunSettings.from_args(_args("run", "--script", "f")).input.typed


@pytest.mark.parametrize(("argv", "says"), [
    (["run", "--deliveries", "0"], "--deliveries must be at least 1, not 0"),
    (["run", "--br", "1.5"], "--br must be in [0, 1], not 1.5"),
    (["run", "--truth", "item=coke"], "--truth: give item, room and person"),
    (["run", "--truth", "colour=red"], "--truth: expected item=I,room=R,person=P"),
    (["run", "--seed", "-1"], "--seed must be a non-negative integer, not -1"),
])
def test_bad_run_settings_raise_one_line(argv: list[str], says: str) -> None:
    with pytest.raises(BadInputError) as exc:
        RunSettings.from_args(_args(*argv))
    assert says in str(exc.value) and "\n" not in str(exc.value)


@pytest.mark.parametrize(("model", "argv", "says"), [
    (ChatSettings, ["chat", "--accuracy", "0"], "--accuracy must be in (0, 1], not 0.0"),
    (ChatSettings, ["chat", "--points", "9"], "--points must be at least 10, not 9"),
    (LearnSettings, ["learn", "--episodes", "0"], "--episodes must be at least 1, not 0"),
    (LearnSettings, ["learn", "--budget", "0"], "--budget must be at least 1, not 0"),
    (LearnSettings, ["learn", "--m-known", "0"], "--m-known must be at least 1, not 0"),
    (LearnSettings, ["learn", "--factor", "time"], "--factor 'time': expected NAME=VALUE"),
    (SimSettings, ["sim", "--br", "-0.1"], "--br must be in [0, 1], not -0.1"),
    (SimSettings, ["sim", "--sim-time", "0"], "--sim-time must be a positive number"),
    (SimSettings, ["sim", "--sim-time", "inf"], "--sim-time must be a positive number"),
    (MonitorSettings, ["monitor", "--count", "0"], "--count must be at least 1, not 0"),
    (MonitorSettings, ["monitor", "--duration", "nan"], "--duration must be a positive number"),
    (MonitorSettings, ["monitor", "--throttle", "-1"], "--throttle must not be negative"),
    (MonitorSettings, ["monitor", "--nice", "20"], "--nice must be in [0, 19], not 20"),
    (MonitorSettings, ["monitor", "--nice", "-1"], "--nice must be in [0, 19], not -1"),
])
def test_bad_command_settings_raise_one_line(model: type, argv: list[str], says: str) -> None:
    with pytest.raises(BadInputError) as exc:
        model.from_args(_args(*argv))
    assert says in str(exc.value) and "\n" not in str(exc.value)


@pytest.mark.parametrize("argv", [
    ["run", "--deliveries", "0"], ["chat", "--seed", "-2"], ["learn", "--episodes", "0"],
    ["sim", "--sim-time", "-1"],
])
def test_the_cli_says_bad_settings_in_one_line_with_exit_2(
        argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"krr-assistant {argv[0]}: error: --")


def test_good_command_settings_are_kept() -> None:
    learn = LearnSettings.from_args(_args("learn", "--factor", "time=noon", "--br", "0.3"))
    assert (learn.factors, learn.br, learn.steps) == ((("time", "noon"),), 0.3, None)
    sim = SimSettings.from_args(_args("sim", "--connect", "tcp/h:1", "--sim-time", "2"))
    assert (sim.connect, sim.sim_time) == (("tcp/h:1",), 2.0)
    assert ChatSettings.from_args(_args("chat", "--once")).once
    watch = MonitorSettings.from_args(_args("monitor", "--robot", "r2", "--no-liveliness"))
    assert (watch.expr, watch.live_expr, watch.nice) == ("krr/r2/**", None, 10)


def test_streams_are_named_reproducible_and_independent() -> None:
    a, b = Streams.from_seed(7), Streams.from_seed(7)
    assert a.learner.random() == b.learner.random()
    assert a.grid.random() != a.listener.random()
    # Each policy solve starts the same stream afresh.
    assert (np.random.default_rng(a.policy).random() == np.random.default_rng(a.policy).random())
    assert Streams.from_seed(8).learner.random() != Streams.from_seed(7).learner.random()


def test_dialog_kind_is_parsed_once_and_auto_resolves_by_size() -> None:
    from assistant.settings import AUTO_FLAT_LIMIT, DialogKind

    assert RunSettings.from_args(_args("run")).dialog is DialogKind.AUTO
    assert RunSettings.from_args(_args("run", "--dialog", "scaled")).dialog is DialogKind.SCALED
    chat = ChatSettings.from_args(_args("chat", "--dialog", "flat"))
    assert chat.dialog is DialogKind.FLAT
    assert DialogKind.AUTO.resolve(AUTO_FLAT_LIMIT) is DialogKind.FLAT
    assert DialogKind.AUTO.resolve(AUTO_FLAT_LIMIT + 1) is DialogKind.SCALED
    assert DialogKind.FLAT.resolve(7500) is DialogKind.FLAT
    with pytest.raises(BadInputError, match=r"^--dialog must be flat, scaled or auto, not 'big'$"):
        RunSettings.from_args(_args("run", "--dialog", "big"))
    with pytest.raises(BadInputError, match="--dialog must be"):
        ChatSettings.from_args(_args("chat", "--dialog", "SCALED"))


def test_bench_dialog_applies_to_the_dialog_experiments_only(capsys) -> None:
    assert main(["bench", "navigation", "--dialog", "scaled", "--trials", "1"]) == 2
    assert "--dialog applies to" in capsys.readouterr().err
    assert main(["bench", "table1", "--dialog", "huge", "--trials", "1"]) == 2
    assert "--dialog must be flat, scaled or auto" in capsys.readouterr().err


def test_the_runtime_bus_follows_the_same_rules_as_every_other_command() -> None:
    from assistant.runtime.main import bus_config
    from bus.errors import ConfigError

    hub = bus_config(RunSettings.from_args(_args("run", "--bus-port", "17500")))
    assert hub.hub == "tcp/127.0.0.1:17500" and hub.mode == "peer"
    joined = bus_config(RunSettings.from_args(_args("run", "--connect", "tcp/127.0.0.1:9")))
    assert joined.connect == ("tcp/127.0.0.1:9",) and joined.mode == "peer"
    client = bus_config(RunSettings.from_args(_args("run", "--client", "--connect",
                                                    "tcp/127.0.0.1:9")))
    assert client.mode == "client" and client.listen == ()
    with pytest.raises(ConfigError, match="--client needs --connect"):
        bus_config(RunSettings.from_args(_args("run", "--client")))

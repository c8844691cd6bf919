"""The `krr-assistant` command line: the composition root that wires the packages together.

Each sub-command lives in its own module with two functions, `add_parser(subparsers)` and
`run(args) -> int`. The product's commands (`assistant/commands/`) are listed below, explicitly,
so a newcomer reads them off one tuple. Packages layered above the product add theirs through
the ``krr_assistant.commands`` entry-point group of their distribution (`bench` comes from
`experiments.command` that way): the product never imports the experiments, and a command
appears exactly when its package is installed.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import io
import os
import signal
import sys
from collections.abc import Sequence
from importlib.metadata import entry_points
from types import ModuleType

from bus.errors import KrrError

#: Sub-command modules in the order `--help` lists them.
COMMAND_MODULES: tuple[str, ...] = (
    "assistant.commands.run",
    "assistant.commands.chat",
    "assistant.commands.learn",
    "assistant.commands.monitor",
    "assistant.commands.sim",
    "assistant.commands.speech_eval",
    "assistant.commands.devices",
    "assistant.commands.replay",
    "assistant.commands.router",
)

EPILOG = """\
examples:
  krr-assistant run                  the main job: type a request, the robot asks and delivers
  krr-assistant chat --verbose       talk with the dialog manager alone, belief shown
  krr-assistant sim --demo           (and `monitor` in another terminal) the robot touring
  krr-assistant learn --seed 3       idle-time R-Max learning, updating the knowledge base
  krr-assistant bench navigation     the paper's Figure 5 (learning curves with extraction)
  krr-assistant <command> --help     everything a command takes
"""


COMMAND_GROUP = "krr_assistant.commands"
"""Entry-point group through which other installed packages add sub-commands."""


def _load(name: str) -> ModuleType:
    return importlib.import_module(name)


def command_modules() -> list[ModuleType]:
    """The product's command modules, then those of the ``krr_assistant.commands`` group."""
    modules = [_load(name) for name in COMMAND_MODULES]
    extra = sorted(entry_points(group=COMMAND_GROUP), key=lambda ep: ep.name)
    return modules + [ep.load() for ep in extra if ep.value not in COMMAND_MODULES]


def build_parser(modules: Sequence[ModuleType]) -> argparse.ArgumentParser:
    """The top-level parser with one sub-parser per command module."""
    parser = argparse.ArgumentParser(
        prog="krr-assistant",
        description=(
            "A delivery robot that talks with people, reasons with P-log knowledge and learns "
            "how hard navigation is with R-Max (after KRR-RL, SIGDIAL 2020)."
        ),
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module in modules:
        module.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; exit code 0 on success, 2 on bad usage or bad input (one line, no trace)."""
    parser = build_parser(command_modules())
    args = parser.parse_args(argv)
    try:
        code = int(args.func(args))
    except KrrError as exc:
        print(f"krr-assistant {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"krr-assistant {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader of our output went away (`... | head`): stop quietly, as Unix tools do.
        # Point stdout at /dev/null so the interpreter's last flush cannot raise again.
        with contextlib.suppress(OSError, ValueError, io.UnsupportedOperation):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 128 + signal.SIGPIPE
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

"""Settings every command shares, built and validated once at the entry point."""

from __future__ import annotations

import argparse
import os
from dataclasses import dataclass
from pathlib import Path

from bus.errors import BadInputError


def default_state_dir() -> Path:
    """The user's state directory for learned knowledge (XDG_STATE_HOME or ~/.local/state)."""
    base = os.environ.get("XDG_STATE_HOME") or str(Path.home() / ".local" / "state")
    return Path(base) / "krr-assistant"


@dataclass(frozen=True, slots=True)
class CommonSettings:
    """Options every command understands (see DESIGN.md, "Command line")."""

    map_path: Path | None
    """Map file (TOML); None means the embedded default office."""
    kb_paths: tuple[Path, ...]
    """Extra P-log programs added to the default knowledge base."""
    state_dir: Path
    """Where learned knowledge (pr-atoms and R-Max counts) lives."""
    seed: int
    """Seed of the command's one `numpy.random.SeedSequence` (`assistant.seeds.Streams`),
    non-negative."""
    json: bool
    """Machine-readable JSON lines instead of prose on stdout."""

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> CommonSettings:
        """Build the settings from parsed command-line arguments.

        Raises:
            BadInputError: A value out of range (one line naming the option).
        """
        if int(args.seed) < 0:
            raise BadInputError(f"--seed must be a non-negative integer, not {args.seed}")
        return cls(
            map_path=Path(args.map) if args.map else None,
            kb_paths=tuple(Path(p) for p in (args.kb or ())),
            state_dir=Path(args.state_dir) if args.state_dir else default_state_dir(),
            seed=int(args.seed),
            json=bool(args.json),
        )


def add_common_options(parser: argparse.ArgumentParser) -> None:
    """Add the options of DESIGN.md that every command takes."""
    g = parser.add_argument_group("common options")
    g.add_argument("--map", metavar="FILE", help="map file (TOML); default: the embedded office")
    g.add_argument(
        "--kb",
        metavar="FILE",
        action="append",
        help="a P-log program added to the default knowledge base (repeatable)",
    )
    g.add_argument(
        "--state-dir",
        metavar="DIR",
        help=f"where learned knowledge lives (default: {default_state_dir()})",
    )
    g.add_argument("--seed", type=int, default=0, metavar="N", help="random seed (default: 0)")
    g.add_argument("--json", action="store_true", help="JSON lines instead of prose on stdout")


def add_bus_options(parser: argparse.ArgumentParser,
                    connect_help: str = "zenoh endpoint to connect to, e.g. a router "
                    "(repeatable)") -> None:
    """Add how a process joins the bus: ``--zenoh-config``, ``--connect``, ``--client``.

    Without any of them the process joins the loopback hub (`bus.config`); the values reach
    `bus.config.ZenohConfig.from_options`.
    """
    parser.add_argument("--zenoh-config", metavar="FILE",
                        help="zenoh JSON5 config (overrides all: router, TLS, users, ACL)")
    parser.add_argument("--connect", metavar="ENDPOINT", action="append", default=[],
                        help=connect_help)
    parser.add_argument("--client", action="store_true",
                        help="join as a zenoh client of the --connect endpoints (e.g. a router)")

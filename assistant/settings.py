"""Settings every command shares, built and validated once at the entry point."""

from __future__ import annotations

import argparse
import enum
import os
from dataclasses import dataclass
from pathlib import Path

from bus.errors import BadInputError
from bus.ros2.wire import KeyStyle, domain_from_env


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


class DialogKind(enum.Enum):
    """Which dialog manager plans (`--dialog`)."""

    FLAT = "flat"
    """The flat POMDP over every request (`assistant.dialog.policy`), the paper's."""
    SCALED = "scaled"
    """The summary-space manager (`assistant.dialog.scaled`): ready in seconds at any size."""
    AUTO = "auto"
    """Flat up to `AUTO_FLAT_LIMIT` requests, scaled above."""

    def resolve(self, n_requests: int) -> DialogKind:
        """FLAT or SCALED for a dialog over `n_requests` requests."""
        if self is DialogKind.AUTO:
            return DialogKind.FLAT if n_requests <= AUTO_FLAT_LIMIT else DialogKind.SCALED
        return self

    @classmethod
    def from_arg(cls, value: str) -> DialogKind:
        """Parse ``--dialog``.

        Raises:
            BadInputError: Not one of flat, scaled, auto (one line).
        """
        try:
            return cls(value)
        except ValueError:
            raise BadInputError(f"--dialog must be flat, scaled or auto, not {value!r}"
                                ) from None


AUTO_FLAT_LIMIT = 30
"""``--dialog auto`` plans flat up to this many requests (the default office's 30), scaled
above: `benchmarks/bench_dialog.py --scale` (docs/benchmarks.md) measures the flat solve at
180 requests at tens of seconds and hundreds of MB, the scaled one in milliseconds, while on
the 30-request office flat is ready in seconds and keeps the paper's policy."""


def add_dialog_option(parser: argparse.ArgumentParser, *, default: str = "auto",
                      help: str | None = None) -> None:
    """Add ``--dialog flat|scaled|auto`` (validated by `DialogKind.from_arg`).

    `default`: the kind when the option is not given; `help`: the option's help text (default:
    the runtime commands' text).
    """
    if help is None:
        help = ("dialog manager: flat (the POMDP over every request), scaled "
                "(summary space, ready in seconds for thousands of requests) or auto "
                f"(flat up to {AUTO_FLAT_LIMIT} requests; default: %(default)s)")
    parser.add_argument("--dialog", default=default, metavar="KIND", help=help)


@dataclass(frozen=True, slots=True)
class Ros2Settings:
    """Whether and how a command speaks ROS 2 (rmw_zenoh's wire format, `bus.ros2`)."""

    enabled: bool
    """``--ros2``: publish and subscribe ROS 2 topics beside our own keys."""
    domain: int
    """The ROS domain: ``--ros-domain`` if given, else ``ROS_DOMAIN_ID``, else 0."""
    keys: KeyStyle
    """``--ros2-keys``: rmw_zenoh's keys, or zenoh-bridge-ros2dds's bare topic names."""

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> Ros2Settings:
        """Build from parsed arguments (BadInputError for a bad domain)."""
        enabled = bool(getattr(args, "ros2", False))
        domain = domain_from_env(getattr(args, "ros_domain", None)) if enabled else 0
        return cls(enabled=enabled, domain=domain,
                   keys=KeyStyle(getattr(args, "ros2_keys", KeyStyle.RMW_ZENOH.value)))


def add_ros2_options(parser: argparse.ArgumentParser, *, what: str | None) -> None:
    """Add ``--ros2`` (helped by ``what``), ``--ros-domain`` and ``--ros2-keys`` (docs/ros2.md).

    ``what=None`` leaves ``--ros2`` out, for a command whose other options say when it speaks
    ROS 2 (`monitor --record-ros2`): only the domain and the key style then.
    """
    g = parser.add_argument_group("ROS 2 (rmw_zenoh's wire format; docs/ros2.md)")
    if what is not None:
        g.add_argument("--ros2", action="store_true", help=what)
    g.add_argument("--ros-domain", type=int, metavar="N",
                   help="ROS domain id, 0-232 (default: $ROS_DOMAIN_ID, else 0)")
    g.add_argument("--ros2-keys", choices=[k.value for k in KeyStyle],
                   default=KeyStyle.RMW_ZENOH.value,
                   help="rmw_zenoh: ROS 2's zenoh middleware (default); bridge: "
                        "zenoh-bridge-ros2dds's bare topic names, for a DDS-only robot")

"""How a process joins the zenoh bus: loopback defaults, the 7447 hub scheme, or a user's file.

The scheme (DESIGN.md: an outside client on this machine reaches the bus at
``tcp/127.0.0.1:7447``):

* Every process opens a zenoh **peer** with multicast scouting off and gossip scouting on.
* It first tries to **listen on the hub endpoint** (``tcp/127.0.0.1:7447`` by default). The
  first process of a bus gets it and becomes the hub.
* If that port is taken, it listens on an ephemeral loopback port instead and **connects to the
  hub**. Gossip tells every peer about the others, so peers also link directly: the bus
  survives the hub process going away, and whichever process starts next takes 7447 over (the
  others keep retrying the hub endpoint and reconnect to it).
* An outside zenoh client (or peer) connects to ``tcp/127.0.0.1:7447`` and sees every key;
  ``krr-assistant monitor`` is such a process.

Tests give each bus its own free port with `ZenohConfig.loopback(port)`. A JSON5 file given
with ``--zenoh-config`` (`ZenohConfig.from_file`) replaces all of this as it is (router, TLS,
users, access control); ``--connect`` endpoints are added to it. This module does not import
zenoh: `bus.zenoh_transport` turns a `ZenohConfig` into sessions and reports a file zenoh
rejects as a `ConfigError` naming the file.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from bus.errors import ConfigError

DEFAULT_HUB = "tcp/127.0.0.1:7447"
"""Where an outside client on the same machine reaches the bus."""

EPHEMERAL = "tcp/127.0.0.1:0"
"""A loopback listener on a port the OS picks (non-hub peers listen so gossip can link them)."""

DEFAULT_LEASE_MS = 2000
"""Link lease: a hung (not exited) peer is dropped, and its tokens vanish, after this long.
A process that exits or is killed is noticed at once, because its TCP links close."""

MODES = ("peer", "client", "router")

RETRY = {"period_init_ms": 250, "period_max_ms": 1000, "period_increase_factor": 2}
"""How often a peer retries an endpoint it lost or never reached."""


@dataclass(frozen=True, slots=True)
class OpenAttempt:
    """One way to open a session: zenoh config ``key -> JSON value`` insertions, or a file."""

    inserts: tuple[tuple[str, str], ...]
    """``(path, json5_value)`` pairs for ``zenoh.Config.insert_json5``, applied in order."""
    base_json5: str | None = None
    """A whole zenoh JSON5 config to start from (the user's file), or None for zenoh's defaults."""
    role: str = "member"
    """"hub" (listens on the hub endpoint), "member" (connects to it) or "file" (user's file)."""
    fallback_on_listen_error: bool = False
    """When True, a listen failure (port taken) moves on to the next attempt."""


@dataclass(frozen=True, slots=True)
class ZenohConfig:
    """Settings of a zenoh session (see the module docstring for the scheme)."""

    hub: str = DEFAULT_HUB
    """The well-known endpoint one process listens on and the others connect to."""
    mode: str = "peer"
    """"peer" (default), "client" (connects only, routes through the router or peer it
    reaches) or "router" (`krr-assistant router`: listens and routes for clients and peers)."""
    connect: tuple[str, ...] = ()
    """Extra endpoints to connect to (e.g. a router on another machine)."""
    listen: tuple[str, ...] | None = None
    """Explicit listen endpoints; None means the hub scheme."""
    lease_ms: int = DEFAULT_LEASE_MS
    """Link lease in milliseconds."""
    file: Path | None = None
    """The user's zenoh JSON5 file, when given (it overrides everything but ``connect``)."""
    file_text: str | None = None
    """That file's text, read once by `from_file`."""

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ConfigError(f"bad zenoh mode {self.mode!r}: use one of {', '.join(MODES)}")
        for endpoint in (self.hub, *self.connect, *(self.listen or ())):
            _check_endpoint(endpoint)
        if self.lease_ms < 100:
            raise ConfigError(f"zenoh lease must be at least 100 ms, not {self.lease_ms}")

    @classmethod
    def loopback(cls, port: int) -> ZenohConfig:
        """The hub scheme on ``tcp/127.0.0.1:<port>`` (tests use a free port per bus)."""
        if not 0 < port < 65536:
            raise ConfigError(f"bad port {port}")
        return cls(hub=f"tcp/127.0.0.1:{port}")

    @classmethod
    def from_file(cls, path: Path | str, connect: Sequence[str] = ()) -> ZenohConfig:
        """A user's zenoh JSON5 config file, used as it is (plus ``connect`` endpoints).

        Raises:
            ConfigError: The file is missing, unreadable, not UTF-8 or empty. (Syntax and
                meaning are checked by zenoh when the session opens, also as ConfigError.)
        """
        p = Path(path)
        try:
            text = p.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise ConfigError(f"zenoh config {p}: no such file") from None
        except UnicodeDecodeError:
            raise ConfigError(f"zenoh config {p}: not UTF-8 text") from None
        except OSError as exc:
            raise ConfigError(f"zenoh config {p}: cannot read ({exc.strerror})") from None
        if not text.strip():
            raise ConfigError(f"zenoh config {p}: empty file")
        return cls(connect=tuple(connect), file=p, file_text=text)

    @classmethod
    def from_options(cls, zenoh_config: str | Path | None, connect: Sequence[str] = (), *,
                     client: bool = False, port: int | None = None) -> ZenohConfig:
        """Settings from ``--zenoh-config FILE``, ``--connect``, ``--client``, ``--bus-port``.

        ``--client`` joins as a zenoh client of the ``--connect`` endpoints (e.g. a router).
        `port`, with neither a file nor endpoints, is the loopback hub's port (`loopback`).

        Raises:
            ConfigError: ``--client`` without an endpoint to connect to.
        """
        if zenoh_config:
            return cls.from_file(zenoh_config, connect)
        if client:
            if not connect:
                raise ConfigError("--client needs --connect ENDPOINT (the router to join)")
            return cls(mode="client", connect=tuple(connect), listen=())
        if connect:
            # Joining a given endpoint: do not compete for the local hub port.
            return cls(connect=tuple(connect), listen=(EPHEMERAL,))
        return cls() if port is None else cls.loopback(port)

    @classmethod
    def router(cls, listen: Sequence[str], zenoh_config: str | None = None) -> ZenohConfig:
        """A zenoh router listening on ``listen`` (`krr-assistant router`).

        From the user's file when given, its listen endpoints replaced by ``listen`` if any.
        """
        if zenoh_config:
            base = cls.from_file(zenoh_config)
            return cls(mode="router", listen=tuple(listen) or None, file=base.file,
                       file_text=base.file_text)
        if not listen:
            raise ConfigError("a router needs at least one --listen ENDPOINT")
        return cls(mode="router", listen=tuple(listen))

    def attempts(self) -> tuple[OpenAttempt, ...]:
        """The session configurations to try, in order."""
        extra = _connect_inserts(self.connect)
        if self.file_text is not None:
            if self.mode == "router":
                extra = (("mode", '"router"'), *extra)
            if self.listen:
                extra = (*extra, ("listen/endpoints", json.dumps(list(self.listen))))
            return (OpenAttempt(inserts=extra, base_json5=self.file_text, role="file"),)
        if self.mode == "router":
            return (OpenAttempt(inserts=(
                ("mode", '"router"'), ("scouting/multicast/enabled", "false"),
                ("transport/link/tx/lease", str(self.lease_ms)),
                ("timestamping/enabled", "true"),
                ("listen/endpoints", json.dumps(list(self.listen or ()))), *extra),
                role="router"),)
        common = (
            ("mode", json.dumps(self.mode)),
            ("scouting/multicast/enabled", "false"),
            ("scouting/gossip/enabled", "true"),
            ("transport/link/tx/lease", str(self.lease_ms)),
            # Samples carry a timestamp: the advanced publishers behind ROS 2's transient-local
            # topics (bus.ros2) need it, and it costs one clock read per sample.
            ("timestamping/enabled", "true"),
            # Re-join a restarted hub within about a second (zenoh's default backs off further).
            ("connect/retry", json.dumps(RETRY)),
        )
        if self.mode == "client":
            connect = (self.hub, *self.connect) if self.listen is None else self.connect
            return (OpenAttempt(inserts=(*common, *_connect_inserts(connect)), role="member"),)
        if self.listen is not None:
            listen = (("listen/endpoints", json.dumps(list(self.listen))),)
            return (OpenAttempt(inserts=(*common, *listen, *extra), role="member"),)
        as_hub = OpenAttempt(
            inserts=(*common, ("listen/endpoints", json.dumps([self.hub])), *extra),
            role="hub",
            fallback_on_listen_error=True,
        )
        as_member = OpenAttempt(
            inserts=(
                *common,
                ("listen/endpoints", json.dumps([EPHEMERAL])),
                *_connect_inserts((self.hub, *self.connect)),
            ),
            role="member",
        )
        return (as_hub, as_member)

    def describe(self) -> str:
        """One line for logs and errors."""
        if self.file is not None:
            return f"zenoh config {self.file}"
        connect = f", connect {', '.join(self.connect)}" if self.connect else ""
        if self.listen is not None:
            listen = f", listening on {', '.join(self.listen)}" if self.listen else ""
            return f"zenoh {self.mode}{listen}{connect}"
        return f"zenoh {self.mode}, hub {self.hub}{connect}"


def _connect_inserts(endpoints: Sequence[str]) -> tuple[tuple[str, str], ...]:
    if not endpoints:
        return ()
    return (("connect/endpoints", json.dumps(list(endpoints))),)


def _check_endpoint(endpoint: str) -> None:
    proto, sep, rest = endpoint.partition("/")
    if not sep or not proto or not rest:
        raise ConfigError(
            f"bad zenoh endpoint {endpoint!r}: expected PROTOCOL/ADDRESS, e.g. tcp/127.0.0.1:7447"
        )

"""`krr-assistant monitor`: print what crosses the bus as it arrives, one line per event.

A person sees pose, belief (with bars), dialog turns, task changes, knowledge updates,
navigation results and which components are alive; ``--json`` prints one JSON object per line
instead (``{"key": ..., "schema": ..., ...fields}``, ``{"key": ..., "error": ...}`` for a bad
payload, ``{"key": ..., "alive": true|false}`` for liveliness). High-rate streams (sim/*, pose,
cmd_vel) are thinned to one line per key every ``--throttle`` seconds; events never are.
Ctrl-C (or SIGTERM) stops it at once and closes the zenoh session.

``--foxglove`` serves a live view to Foxglove-compatible viewers instead of printing (port
``--port``, default 8765) and ``--record FILE.mcap`` records every sample as sent plus the view
channels (`assistant.watch.foxglove_view`); ``--record-ros2 DIR`` records the ROS 2 topics of
``--ros-domain`` to a new rosbag2 folder for ROS tools (`assistant.watch.ros2_recorder`). The
three combine. Either way the monitor is read-only: it declares no publisher
(`assistant.watch.bridge` takes a `bus.protocols.BusReader`; the rosbag recorder only
subscribes).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import math
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from assistant.bars import bar
from assistant.commands import stop_on_signals
from assistant.settings import (
    CommonSettings,
    add_bus_options,
    add_common_options,
    add_ros2_options,
)
from bus import codec
from bus.config import ZenohConfig
from bus.errors import BadInputError
from bus.keyexpr import check_expr
from bus.keys import ALL_ROBOTS, Keys, robot_of
from bus.messages import (
    Belief,
    Clock,
    CmdVel,
    DeliveryRequest,
    DialogTurn,
    ErrorReply,
    KnowledgeUpdate,
    Message,
    MoveResult,
    NavGoal,
    NavResult,
    Odom,
    Pose,
    Scan,
    TaskEvent,
    Truth,
    Walkers,
)
from bus.protocols import BadPayload, LivelinessEvent, Received, Transport
from bus.ros2.wire import KeyStyle, domain_from_env
from bus.zenoh_transport import ZenohTransport

STREAMS: tuple[type, ...] = (Clock, Scan, Odom, Truth, Walkers, CmdVel, Pose)
"""Message types published at sensor/control rates (thinned by --throttle)."""

BAR = 10
"""Characters of a belief bar."""

NICE = 10
"""Niceness a monitor adds to itself by default (``--nice``): it watches the robot, so under
CPU contention the simulator and the runtime come first (weight 110 against their 1024)."""


def add_parser(sub: Any) -> None:
    """Register `monitor` on the top-level sub-parsers."""
    p = sub.add_parser(
        "monitor",
        help="subscribe to the bus and print pose, belief, dialog, task and knowledge events",
        description="Print bus traffic as it arrives: one readable line per event, or JSON lines "
        "with --json. Joins the local bus (tcp/127.0.0.1:7447) unless told otherwise.",
    )
    p.add_argument("--key", metavar="EXPR", help="key expression (default: krr/** or the robot's)")
    p.add_argument("--robot", metavar="ID", help="only this robot's keys (krr/ID/**)")
    add_bus_options(p, "zenoh endpoint to connect to, e.g. tcp/10.0.0.5:7447 (repeatable)")
    p.add_argument("--bus-port", type=int, metavar="PORT",
                   help="loopback port of the bus hub (default: 7447)")
    p.add_argument("--count", type=int, metavar="N",
                   help="stop after N messages (with --record-ros2: N messages in the bag)")
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")
    p.add_argument(
        "--throttle", type=float, default=0.5, metavar="S",
        help="at most one line per stream key every S seconds (0: print all; default 0.5)",
    )
    p.add_argument("--no-liveliness", action="store_true", help="do not report alive/gone")
    p.add_argument("--nice", type=int, default=NICE, metavar="N",
                   help=f"lower this process's CPU priority by N, 0-19 (default {NICE}): an "
                        "observer yields the CPU to the robot's own processes")
    view = p.add_argument_group("live view and recording (instead of printing)")
    view.add_argument("--foxglove", action="store_true",
                      help="serve a live view to Foxglove-compatible viewers (ws://HOST:PORT)")
    view.add_argument("--port", type=int, default=8765, metavar="PORT",
                      help="port of the live view (default: 8765; 0: any free port)")
    view.add_argument("--host", default="127.0.0.1", metavar="ADDR",
                      help="address the live view listens on (default: 127.0.0.1)")
    view.add_argument("--record", metavar="FILE.mcap",
                      help="record every sample as sent, plus the view channels, to an MCAP file")
    view.add_argument("--record-ros2", metavar="DIR",
                      help="record the ROS 2 topics of --ros-domain to DIR, a new rosbag2 "
                           "folder (MCAP storage, CDR as sent, each topic's QoS): `ros2 bag "
                           "play DIR`, or open its .mcap in Foxglove; beside --record, both "
                           "are written")
    add_ros2_options(p, what=None)
    add_common_options(p)
    p.set_defaults(func=run)


@dataclass(frozen=True, slots=True)
class MonitorSettings:
    """What `monitor` is told, validated once from the command line."""

    common: CommonSettings
    """The options every command takes (only ``--json`` matters here)."""
    expr: str
    """The key expression watched (``--key``, else the robot's keys or every robot's)."""
    live_expr: str | None
    """Liveliness tokens reported as alive/gone (None: ``--no-liveliness``)."""
    zenoh_config: str | None
    """A zenoh JSON5 config file (overrides `connect`)."""
    connect: tuple[str, ...]
    """Zenoh endpoints to connect to (none: the loopback hub scheme)."""
    count: int | None
    """Stop after this many messages, at least 1 (None: no limit)."""
    duration: float | None
    """Stop after this many seconds, positive (None: until Ctrl-C)."""
    throttle: float
    """At most one line per stream key every this many seconds, not negative (0: all)."""
    client: bool = False
    """Join as a zenoh client of the `connect` endpoints (``--client``)."""
    foxglove: bool = False
    """Serve the live view (``--foxglove``) instead of printing."""
    port: int = 8765
    """Port of the live view, in [0, 65535] (0: any free port)."""
    host: str = "127.0.0.1"
    """Address the live view listens on."""
    record: Path | None = None
    """MCAP file to record to (``--record``), or None."""
    record_ros2: Path | None = None
    """New rosbag2 folder to record the ROS 2 topics to (``--record-ros2``), or None."""
    ros_domain: int = 0
    """The ROS domain recorded: ``--ros-domain``, else ``ROS_DOMAIN_ID``, else 0."""
    ros2_keys: KeyStyle = KeyStyle.RMW_ZENOH
    """``--ros2-keys``: with ``bridge``, zenoh-bridge-ros2dds's bare topic keys are recorded too."""
    nice: int = NICE
    """Niceness added to this process (``--nice``), in [0, 19]."""

    @property
    def viewing(self) -> bool:
        """True when the monitor serves a view or records instead of printing."""
        return self.foxglove or self.record is not None or self.record_ros2 is not None

    @property
    def view(self) -> bool:
        """True when the Foxglove view runs (a live view or an own-key MCAP recording)."""
        return self.foxglove or self.record is not None

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> MonitorSettings:
        """The settings of the parsed command line of `monitor`.

        Raises:
            BadInputError: A value out of range (one line naming the option).
        """
        common = CommonSettings.from_args(args)
        if args.count is not None and args.count < 1:
            raise BadInputError(f"--count must be at least 1, not {args.count}")
        if args.duration is not None and not (args.duration > 0
                                              and math.isfinite(args.duration)):
            raise BadInputError(f"--duration must be a positive number of seconds, not "
                                f"{args.duration}")
        if args.throttle < 0:
            raise BadInputError(f"--throttle must not be negative, not {args.throttle}")
        expr = check_expr(args.key or (Keys(args.robot).everything if args.robot
                                       else ALL_ROBOTS))
        live_expr = Keys(args.robot).alive_all if args.robot else "krr/*/alive/*"
        port = getattr(args, "port", 8765)
        if not 0 <= port < 65536:
            raise BadInputError(f"--port must be in [0, 65535], not {port}")
        nice = getattr(args, "nice", NICE)
        if not 0 <= nice <= 19:
            raise BadInputError(f"--nice must be in [0, 19], not {nice}")
        record = getattr(args, "record", None)
        if record is not None and Path(record).is_dir():
            raise BadInputError(f"--record {record}: is a folder, give a file name")
        record_ros2 = getattr(args, "record_ros2", None)
        if record_ros2 is not None and Path(record_ros2).exists():
            raise BadInputError(f"--record-ros2 {record_ros2}: exists; a rosbag2 is a new "
                                "folder, give a path that does not exist yet")
        ros_domain = domain_from_env(getattr(args, "ros_domain", None)) if record_ros2 else 0
        return cls(common=common, expr=expr, live_expr=None if args.no_liveliness else live_expr,
                   zenoh_config=args.zenoh_config, connect=tuple(args.connect),
                   count=args.count, duration=args.duration, throttle=float(args.throttle),
                   client=bool(getattr(args, "client", False)),
                   foxglove=bool(getattr(args, "foxglove", False)), port=port,
                   host=getattr(args, "host", "127.0.0.1"),
                   record=Path(record) if record else None,
                   record_ros2=Path(record_ros2) if record_ros2 else None,
                   ros_domain=ros_domain,
                   ros2_keys=KeyStyle(getattr(args, "ros2_keys", KeyStyle.RMW_ZENOH.value)),
                   nice=nice)


def run(args: argparse.Namespace) -> int:
    """Monitor until Ctrl-C, --count or --duration."""
    settings = MonitorSettings.from_args(args)
    if settings.nice:
        # Before zenoh's and the live server's threads start, so they inherit it.
        os.nice(settings.nice)
    config = ZenohConfig.from_options(settings.zenoh_config, settings.connect,
                                      client=settings.client, port=args.bus_port)
    if settings.viewing:
        from assistant.commands.monitor_view import run_view

        return run_view(settings, config)
    monitor = Monitor(out=sys.stdout, as_json=settings.common.json, throttle=settings.throttle,
                      count=settings.count)
    asyncio.run(_main(config, settings.expr, settings.live_expr, monitor, settings.duration))
    return 0


async def _main(
    config: ZenohConfig,
    expr: str,
    live_expr: str | None,
    monitor: Monitor,
    duration: float | None,
) -> None:
    stop = stop_on_signals()
    async with await ZenohTransport.open(config) as bus:
        role = {"hub": f"listening on {config.hub}", "member": f"joined via {config.hub}"}.get(
            bus.role, config.describe())
        if config.connect and config.file is None:
            role = f"connected to {', '.join(config.connect)}"
        print(f"monitor: {expr} ({role}); Ctrl-C to stop", file=sys.stderr, flush=True)
        await watch(bus, expr, live_expr, monitor, stop, duration)


async def watch(
    bus: Transport,
    expr: str,
    live_expr: str | None,
    monitor: Monitor,
    stop: asyncio.Event,
    duration: float | None = None,
) -> None:
    """Print from ``bus`` until ``stop`` is set, the count is reached or ``duration`` passes."""
    sub = bus.subscribe(expr, maxsize=1024)
    live = bus.watch_liveliness(live_expr) if live_expr else None

    async def pump_messages() -> None:
        async for item in sub:
            monitor.received(item)
            if monitor.done:
                stop.set()
                return

    async def pump_liveliness() -> None:
        if live is not None:
            async for event in live:
                monitor.liveliness(event)
                if monitor.done:
                    stop.set()
                    return

    async with asyncio.TaskGroup() as tg:
        tasks = [
            tg.create_task(pump_messages(), name="monitor-messages"),
            tg.create_task(pump_liveliness(), name="monitor-liveliness"),
        ]
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(stop.wait(), duration)
        for task in tasks:
            task.cancel()
    await sub.close()
    if live is not None:
        await live.close()


class Monitor:
    """Turns bus items into printed lines (prose or JSON) and counts them."""

    def __init__(
        self,
        out: TextIO,
        *,
        as_json: bool,
        throttle: float,
        count: int | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.out = out
        self.as_json = as_json
        self.throttle = throttle
        self.count = count
        self.printed = 0
        self.output_closed = False
        """True once the reader went away (e.g. ``monitor | head``)."""
        self._clock = clock
        self._last: dict[str, float] = {}

    @property
    def done(self) -> bool:
        """True once ``count`` messages were printed or nobody reads the output any more."""
        return self.output_closed or (self.count is not None and self.printed >= self.count)

    def received(self, item: Received) -> bool:
        """Print one item (unless thinned); returns `done`."""
        key, msg = item
        if not isinstance(msg, BadPayload) and self._thinned(key, msg):
            return self.done
        if self.as_json:
            if isinstance(msg, BadPayload):
                obj: dict[str, Any] = {"key": key, "error": msg.error,
                                       "payload": msg.payload[:200].decode("utf-8", "replace")}
            else:
                obj = {"key": key, **codec.to_json_obj(msg)}
            self._emit(json.dumps(obj, ensure_ascii=False))
        else:
            self._emit(format_line(key, msg))
        self.printed += 1
        return self.done

    def liveliness(self, event: LivelinessEvent) -> None:
        """Print that a component appeared or went away."""
        if self.as_json:
            self._emit(json.dumps({"key": event.key, "alive": event.alive}))
        else:
            state = "alive" if event.alive else "GONE"
            self._emit(f"{'':>9} {_robot(event.key):<7} {event.key.rsplit('/', 1)[-1]} {state}")

    def _thinned(self, key: str, msg: Message) -> bool:
        if self.throttle <= 0 or not isinstance(msg, STREAMS):
            return False
        now = self._clock()
        last = self._last.get(key)
        if last is not None and now - last < self.throttle:
            return True
        self._last[key] = now
        return False

    def _emit(self, line: str) -> None:
        if self.output_closed:
            return
        try:
            self.out.write(line + "\n")
            self.out.flush()
        except BrokenPipeError:
            self.output_closed = True
            _silence(self.out)


def _silence(out: TextIO) -> None:
    """Point a closed pipe at /dev/null so the interpreter's final flush stays quiet."""
    with contextlib.suppress(OSError, ValueError, AttributeError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, out.fileno())
        os.close(devnull)


# --- prose ---------------------------------------------------------------------------------


def _robot(key: str) -> str:
    return robot_of(key) or "-"


def _deg(rad: float) -> str:
    return f"{math.degrees(rad):6.1f}°"


def _describe(msg: Message) -> str:  # one branch per message type, flat on purpose
    if isinstance(msg, Pose):
        sx, sy = math.sqrt(max(msg.covariance[0], 0.0)), math.sqrt(max(msg.covariance[4], 0.0))
        return (f"pose     x={msg.x:7.3f} y={msg.y:7.3f} θ={_deg(msg.theta)} cell={msg.cell} "
                f"σ=({sx:.3f}, {sy:.3f}) m")
    if isinstance(msg, Belief):
        slots = "  ".join(
            f"{slot} {best} {bar(p, BAR)} {p:.2f}"
            for slot, values in msg.marginals.items() if values
            for best, p in [max(values.items(), key=lambda kv: kv[1])]
        )
        top = ""
        if msg.top:
            r = msg.top[0]
            top = f"  top {r.request.item}/{r.request.room}/{r.request.person} {r.probability:.2f}"
        return f"belief   {msg.task_id} turn {msg.turn} H={msg.entropy:.2f} bits  {slots}{top}"
    if isinstance(msg, DialogTurn):
        heard = f'"{msg.heard}"' if msg.heard else "(nothing)"
        slots = "".join(f" {k}={v}" for k, v in msg.slots.items())
        said = f' robot: "{msg.utterance}"' if msg.utterance else ""
        return (f"dialog   {msg.task_id} turn {msg.turn} heard {heard} "
                f"({msg.confidence:.2f}, {msg.observation}{slots}) -> {msg.action}{said}")
    if isinstance(msg, TaskEvent):
        req = f" {msg.request.item}/{msg.request.room}/{msg.request.person}" if msg.request else ""
        outcome = "" if msg.outcome is None else f" outcome={msg.outcome.value}"
        note = f" - {msg.message}" if msg.message else ""
        return f"task     {msg.task_id} {msg.state.value}{req} {msg.progress:.0%}{outcome}{note}"
    if isinstance(msg, KnowledgeUpdate):
        rates = ", ".join(
            f"{r.area}{'@' + ','.join(r.factors.values()) if r.factors else ''} "
            f"{r.success_rate:.2f} (n={r.trials})" for r in msg.rates[:6]
        )
        more = f" +{len(msg.rates) - 6} more" if len(msg.rates) > 6 else ""
        return (f"knowledge v{msg.version}: {rates or 'no rates'}{more}; episodes {msg.episodes}"
                + (f" - {msg.message}" if msg.message else ""))
    if isinstance(msg, NavGoal):
        where = msg.goal or "cell"
        return f"nav goal {msg.task_id} -> {where}{'' if msg.cell is None else ' ' + str(msg.cell)}"
    if isinstance(msg, NavResult):
        return (f"nav done {msg.task_id} {msg.status.value} steps={msg.steps} cost={msg.cost:.1f}"
                + (f" - {msg.message}" if msg.message else ""))
    if isinstance(msg, MoveResult):
        return (f"move     {msg.move.value:<5} {msg.start}->{msg.end} {msg.outcome}"
                + (" BLOCKED" if msg.blocked else ""))
    if isinstance(msg, CmdVel):
        return f"cmd_vel  v={msg.v:6.3f} m/s ω={msg.omega:6.3f} rad/s"
    if isinstance(msg, Scan):
        near = min(msg.ranges) if msg.ranges else float("nan")
        return f"scan     {len(msg.ranges)} beams, nearest {near:.2f} m (max {msg.range_max:.1f})"
    if isinstance(msg, Odom):
        return f"odom     dx={msg.dx:.4f} dy={msg.dy:.4f} dθ={_deg(msg.dtheta)}"
    if isinstance(msg, Truth):
        return f"truth    x={msg.x:7.3f} y={msg.y:7.3f} θ={_deg(msg.theta)}"
    if isinstance(msg, Walkers):
        blocked = ", ".join(msg.blocked) or "none"
        return f"walkers  {len(msg.positions)} walking, blocked: {blocked}"
    if isinstance(msg, Clock):
        return f"clock    step {msg.step}"
    if isinstance(msg, DeliveryRequest):
        who = f" from {msg.sender}" if msg.sender else ""
        return f'request  "{msg.text}"{who}' + (f" id={msg.request_id}" if msg.request_id else "")
    if isinstance(msg, ErrorReply):
        return f"error    about {msg.about}: {msg.message}"
    return type(msg).__name__  # pragma: no cover - every type is handled above


def format_line(key: str, msg: Message | BadPayload) -> str:
    """One readable line: sim time, robot, then what the message says."""
    if isinstance(msg, BadPayload):
        return f"{'':>9} {_robot(key):<7} BAD PAYLOAD on {key}: {msg.error}"
    return f"{msg.stamp:9.3f} {_robot(key):<7} {_describe(msg)}"

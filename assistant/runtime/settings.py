"""Settings of `krr-assistant run`: built and validated once, from the command line."""

from __future__ import annotations

import argparse
import enum
from dataclasses import dataclass
from pathlib import Path

from assistant.settings import CommonSettings, DialogKind, Ros2Settings
from bus.errors import BadInputError
from bus.ros2.wire import KeyStyle, check_name


class InputMode(enum.Enum):
    """Where the person's words come from."""

    TEXT = "text"
    """Typed lines on stdin."""
    SCRIPT = "script"
    """Lines read from a file (``--script``), as a person would type them."""
    AUDIO = "audio"
    """A headless simulated person playing WAV recordings (``--audio``)."""
    MIC = "mic"
    """The microphone (``--mic``)."""

    @property
    def typed(self) -> bool:
        """True when the words arrive as text, parsed exactly (no recogniser errors)."""
        return self in (InputMode.TEXT, InputMode.SCRIPT)


class Asr(enum.Enum):
    """The recogniser of audio and microphone runs (`speech.backends.make_recognizer`)."""

    AUTO = "auto"
    """vosk when a model is configured, else pocketsphinx's bundled US-English model."""
    POCKETSPHINX = "pocketsphinx"
    VOSK = "vosk"
    TEXT = "text"
    """The text front end on the recordings' names (no audio decoding)."""


class Tts(enum.Enum):
    """The robot's voice."""

    PYTTSX3 = "pyttsx3"
    """pyttsx3 with espeak-ng: aloud, or to WAV files in headless runs."""
    NONE = "none"
    """Text only."""


class SimKind(enum.Enum):
    """Where the legs of a delivery are driven."""

    BULLET = "bullet"
    """The pybullet world (a child process) over the bus."""
    GRID = "grid"
    """The fast grid simulator in this process (long scripted runs, dialog-side tests)."""


NO_ROS2 = Ros2Settings(enabled=False, domain=0, keys=KeyStyle.RMW_ZENOH)
"""ROS 2 off (the default)."""


class NavKind(enum.Enum):
    """Who drives a leg (``--nav``)."""

    OWN = "own"
    """Our navigation: the EKF and the learned policy, move by move (`nav`)."""
    NAV2 = "nav2"
    """Nav2's ``navigate_to_pose`` action, one goal per leg (ROS 2)."""


@dataclass(frozen=True, slots=True)
class Ros2Topics:
    """The ROS 2 names ``run --ros2`` speaks (overridable for robots that remap them)."""

    scan: str = "/scan"
    """The robot's lidar (sensor_msgs/LaserScan)."""
    odom: str = "/odom"
    """The robot's odometry (nav_msgs/Odometry); its publisher's token says the robot is there."""
    cmd_vel: str = "/cmd_vel"
    """Drive commands to the robot (geometry_msgs/Twist)."""
    state_prefix: str = "/krr"
    """Where our own state goes: ``<prefix>/belief`` (krr_assistant_msgs/Belief),
    ``<prefix>/dialog`` (DialogTurn), ``<prefix>/task`` (TaskEvent)."""
    nav2_action: str = "/navigate_to_pose"
    """Nav2's NavigateToPose action (``--nav nav2``)."""

    @property
    def belief(self) -> str:
        """The belief topic."""
        return self.state_prefix + "/belief"

    @property
    def dialog(self) -> str:
        """The dialog-turn topic."""
        return self.state_prefix + "/dialog"

    @property
    def task(self) -> str:
        """The task-event topic."""
        return self.state_prefix + "/task"

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> Ros2Topics:
        """The names given on the command line, checked (BadInputError naming the option)."""
        names = {}
        for field, option in (("scan", "ros2_scan"), ("odom", "ros2_odom"),
                              ("cmd_vel", "ros2_cmd_vel"), ("state_prefix", "ros2_state_prefix"),
                              ("nav2_action", "nav2_action")):
            value = getattr(args, option, None)
            if value is not None:
                names[field] = check_name(f"name for --{option.replace('_', '-')}", value)
        return cls(**names)


DEFAULT_TOPICS = Ros2Topics()
"""The ROS 2 names of a robot that remaps nothing."""


@dataclass(frozen=True, slots=True)
class RunSettings:
    """Everything the runtime is told at start-up."""

    common: CommonSettings
    """The options every command takes (map, knowledge, state, seed, JSON)."""
    input: InputMode = InputMode.TEXT
    """Where the person's words come from."""
    script: Path | None = None
    """--script FILE: one line per input, as a person would type them."""
    audio_dir: Path | None = None
    """--audio DIR: WAV recordings named by their text (see speech.recordings)."""
    truth: tuple[str, str, str] | None = None
    """--truth: the simulated person's true request in audio runs (None: drawn from the prior)."""
    deliveries: int = 1
    """Audio runs: how many deliveries the simulated person asks for (at least 1)."""
    asr: Asr = Asr.AUTO
    """The recogniser of audio and microphone runs."""
    vosk_model: Path | None = None
    """--vosk-model DIR: a vosk model folder (None: $VOSK_MODEL_PATH or vosk's usual folders)."""
    calibration: str | None = None
    """--calibration: a calibration file (`speech.calibration`), "assumed" for the assumed
    channel, or None for the recogniser's shipped calibration (the assumed channel if none)."""
    tts: Tts = Tts.PYTTSX3
    """The robot's voice (scripted runs are always silent)."""
    out_dir: Path = Path("out/run")
    """Where headless runs write the robot's spoken questions as WAV files."""
    robot: str = "robot1"
    """Robot id on the bus: every key is under ``krr/<robot>/``."""
    zenoh_config: Path | None = None
    """A zenoh JSON5 config file (None: the loopback hub on `bus_port`)."""
    bus_port: int = 7447
    """Loopback port of the bus hub (the simulator child connects to it)."""
    sim: SimKind = SimKind.BULLET
    """Where the legs of a delivery are driven."""
    spawn_sim: bool = True
    """Start the simulator process (False: connect to one already on the bus)."""
    gui: bool = False
    """Open the pybullet window of the simulator child."""
    realtime: bool = False
    """Simulate at wall-clock speed (default: as fast as the controller keeps up)."""
    br: float | None = None
    """Blocking rate of the walkers, in [0, 1] (None: the map's)."""
    learn: bool = True
    """Idle-time R-Max learning while no delivery is active."""
    learn_budget: int = 0
    """Episodes of learning at most, the first practice included (0: until interrupted)."""
    learn_chunk: int | None = None
    """Episodes per idle-learning session (None: `assistant.runtime.learning.LEARN_CHUNK`)."""
    sim_timeout_s: float = 60.0
    """How long to wait for the simulator to come up, in seconds."""
    mic_device: str | None = None
    """--mic-device: the input device's index or (part of its) name (None: the default)."""
    speaker_device: str | None = None
    """--speaker-device: the output device's index or (part of its) name (None: the default)."""
    echo_gate: bool = False
    """``--echo-gate`` (with --mic): judge the microphone against what the robot played, so its
    own voice leaking into the microphone is nobody's turn (`speech.echo_gate`)."""
    connect: tuple[str, ...] = ()
    """Zenoh endpoints to join instead of the loopback hub (``--connect``, e.g. a router)."""
    client: bool = False
    """Join as a zenoh client of the `connect` endpoints (``--client``)."""
    dialog: DialogKind = DialogKind.AUTO
    """Which dialog manager plans (``--dialog``; auto: by the number of requests)."""
    ros2: Ros2Settings = NO_ROS2
    """``--ros2``: drive a ROS 2 robot (no simulator spawned) and publish our state on ROS 2."""
    topics: Ros2Topics = DEFAULT_TOPICS
    """The ROS 2 names spoken with `ros2`."""
    nav: NavKind = NavKind.OWN
    """Who drives a leg; `NavKind.NAV2` implies `ros2`."""
    leg_timeout_s: float = 600.0
    """How long a leg may take before it counts as failed (a Nav2 goal is then cancelled)."""
    command_delay: int | None = None
    """Control periods between the odometry a command answers and the period it drives,
    minus one (None: `bus.messages.COMMAND_LAG_PERIODS` for our lock-stepped simulator, 0
    for a ROS 2 robot, which drives each Twist as it arrives)."""

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> RunSettings:
        """The settings of the parsed command line of `run`.

        Raises:
            BadInputError: A value out of range or a malformed ``--truth`` (one line naming the
                option).
        """
        if args.deliveries < 1:
            raise BadInputError(f"--deliveries must be at least 1, not {args.deliveries}")
        chunk = getattr(args, "learn_chunk", None)
        if chunk is not None and chunk < 1:
            raise BadInputError(f"--learn-chunk must be at least 1, not {chunk}")
        if args.br is not None and not 0.0 <= args.br <= 1.0:
            raise BadInputError(f"--br must be in [0, 1], not {args.br}")
        nav = NavKind(getattr(args, "nav", NavKind.OWN.value))
        ros_args = vars(args) | ({"ros2": True} if nav is NavKind.NAV2 else {})
        ros2 = Ros2Settings.from_args(argparse.Namespace(**ros_args))
        if ros2.enabled and args.sim == SimKind.GRID.value:
            raise BadInputError("--ros2 drives a ROS 2 robot: it cannot go with --sim grid")
        leg_timeout = float(getattr(args, "leg_timeout", 600.0))
        if not leg_timeout > 0:
            raise BadInputError(f"--leg-timeout must be a positive number of seconds, not "
                                f"{leg_timeout}")
        delay = getattr(args, "ros2_command_delay", None)
        if delay is not None and delay < 0:
            raise BadInputError(f"--ros2-command-delay must be at least 0, not {delay}")
        mode = (InputMode.SCRIPT if args.script else InputMode.AUDIO if args.audio
                else InputMode.MIC if args.mic else InputMode.TEXT)
        return cls(
            common=CommonSettings.from_args(args), input=mode,
            script=Path(args.script) if args.script else None,
            audio_dir=Path(args.audio) if args.audio else None,
            truth=parse_truth(args.truth), deliveries=int(args.deliveries), asr=Asr(args.asr),
            vosk_model=Path(args.vosk_model) if args.vosk_model else None, tts=Tts(args.tts),
            calibration=getattr(args, "calibration", None),
            out_dir=Path(args.out), robot=args.robot,
            zenoh_config=Path(args.zenoh_config) if args.zenoh_config else None,
            bus_port=int(args.bus_port),
            sim=SimKind(args.sim), spawn_sim=not (args.no_sim or ros2.enabled),
            gui=bool(args.gui),
            realtime=bool(args.realtime), br=args.br,
            learn=not args.no_learn, learn_budget=int(args.learn_budget), learn_chunk=chunk,
            mic_device=getattr(args, "mic_device", None),
            speaker_device=getattr(args, "speaker_device", None),
            echo_gate=bool(getattr(args, "echo_gate", False)),
            connect=tuple(getattr(args, "connect", ())),
            client=bool(getattr(args, "client", False)),
            dialog=DialogKind.from_arg(getattr(args, "dialog", "auto")),
            ros2=ros2, topics=Ros2Topics.from_args(args), nav=nav,
            leg_timeout_s=leg_timeout, command_delay=delay)


def parse_truth(text: str | None) -> tuple[str, str, str] | None:
    """``item=coke,room=room2,person=bob`` -> ("coke", "room2", "bob").

    Raises:
        BadInputError: Not three ``key=value`` fields naming item, room and person.
    """
    if text is None:
        return None
    fields: dict[str, str] = {}
    for part in text.split(","):
        key, sep, value = part.partition("=")
        if not sep or key.strip() not in ("item", "room", "person") or not value.strip():
            raise BadInputError(f"--truth: expected item=I,room=R,person=P, got {text!r}")
        fields[key.strip()] = value.strip()
    if len(fields) != 3:
        raise BadInputError(f"--truth: give item, room and person, got {text!r}")
    return (fields["item"], fields["room"], fields["person"])

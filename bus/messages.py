"""What crosses processes: every message on the bus, one frozen dataclass per schema.

Each message class carries a type tag and version in ``SCHEMA`` (``"krr.<name>/1"``) and a
``stamp`` field (seconds; the simulator clock when simulated, so a seeded run replays exactly).
Units are SI and angles radians, stated in each field's docstring. The wire format (UTF-8 JSON)
is derived from these fields by `bus.codec`; nothing here is hand-encoded. All classes are
keyword-only: ``Pose(stamp=t, x=1.0, y=2.0, theta=0.0, cell=(1, 2))``.

Conventions (docs/architecture.md, "Conventions"): a cell is ``(x, y)`` ints, x to the right,
y up, 0-based; world metres have cell (x, y) centred at ((x + 0.5) * cell_size,
(y + 0.5) * cell_size); theta is measured counter-clockwise from +x. Covariances are 3x3 over
(x, y, theta), row-major, as a tuple of 9 floats. Non-finite floats (NaN, inf) never go on the
wire: a lidar beam without a return is reported as ``range_max``.

Commands are verbs or goals (`CmdVel`, `NavGoal`, `DeliveryRequest`); results and reports are
nouns (`NavResult`, `MoveResult`, `TaskEvent`, `ErrorReply`).
"""

from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import ClassVar, NamedTuple, TypeAlias

ZERO_COVARIANCE: tuple[float, ...] = (0.0,) * 9
"""A 3x3 zero covariance (exact knowledge), row-major."""


def _empty() -> Mapping[str, str]:
    return MappingProxyType({})


def _check_len(name: str, value: tuple[object, ...], n: int) -> None:
    if len(value) != n:
        raise ValueError(f"{name} must have {n} elements, not {len(value)}")


class Move(enum.Enum):
    """One grid move; UP is +y (docs/architecture.md, "Conventions")."""

    UP = "up"
    DOWN = "down"
    LEFT = "left"
    RIGHT = "right"

    @property
    def delta(self) -> tuple[int, int]:
        """The cell offset ``(dx, dy)`` of the intended move."""
        return _DELTAS[self]


_DELTAS: dict[Move, tuple[int, int]] = {
    Move.UP: (0, 1),
    Move.DOWN: (0, -1),
    Move.LEFT: (-1, 0),
    Move.RIGHT: (1, 0),
}


class NavStatus(enum.Enum):
    """How a navigation task ended (expected failures are data, not exceptions)."""

    SUCCEEDED = "succeeded"
    """The goal cell was reached."""
    FAILED = "failed"
    """The task could not reach the goal (e.g. no path, robot stuck)."""
    TRUNCATED = "truncated"
    """The step budget ran out (truncation, not a terminal state)."""
    CANCELLED = "cancelled"
    """Cancelled by its requester."""
    INTERRUPTED = "interrupted"
    """Lost the simulator or localisation mid-task."""


# --- simulator (producer: sim_world) ---------------------------------------------------------


@dataclass(frozen=True, slots=True, kw_only=True)
class Clock:
    """Simulation time, published by the simulator (`sim/clock`)."""

    SCHEMA: ClassVar[str] = "krr.clock/1"
    stamp: float
    """Simulated time in seconds since the world started."""
    step: int = 0
    """Physics steps taken since the world started."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Scan:
    """One planar lidar sweep in the robot frame (`sim/scan`)."""

    SCHEMA: ClassVar[str] = "krr.scan/1"
    stamp: float
    """Time of the sweep, seconds."""
    angle_min: float
    """Angle of the first beam, radians, counter-clockwise from the robot's +x (forward)."""
    angle_increment: float
    """Angle between consecutive beams, radians."""
    range_max: float
    """Maximum range, metres; beams without a return (or dropped out) report this value."""
    ranges: tuple[float, ...]
    """Measured range per beam, metres."""
    range_min: float = 0.0
    """Minimum valid range, metres."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Odom:
    """Wheel odometry increment since the previous `Odom`, in the robot frame (`sim/odom`)."""

    SCHEMA: ClassVar[str] = "krr.odom/1"
    stamp: float
    """Time at the end of the increment, seconds."""
    dx: float
    """Forward displacement, metres, in the robot frame at the start of the increment."""
    dy: float
    """Leftward displacement, metres, in the robot frame at the start of the increment."""
    dtheta: float
    """Heading change, radians (counter-clockwise positive)."""
    dt: float = 0.0
    """Duration of the increment, seconds."""
    covariance: tuple[float, ...] = ZERO_COVARIANCE
    """3x3 covariance of (dx, dy, dtheta), row-major (m^2, m*rad, rad^2)."""

    def __post_init__(self) -> None:
        _check_len("Odom.covariance", self.covariance, 9)


@dataclass(frozen=True, slots=True, kw_only=True)
class Truth:
    """Ground-truth robot pose, for evaluation only: nothing may steer by it (`sim/truth`)."""

    SCHEMA: ClassVar[str] = "krr.truth/1"
    stamp: float
    """Time, seconds."""
    x: float
    """World x, metres."""
    y: float
    """World y, metres."""
    theta: float
    """Heading, radians, counter-clockwise from +x, in (-pi, pi]."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Walkers:
    """Where the walkers are and which blocking areas they block now (`sim/walkers`)."""

    SCHEMA: ClassVar[str] = "krr.walkers/1"
    stamp: float
    """Time, seconds."""
    positions: tuple[tuple[float, float], ...]
    """World (x, y) of each walker, metres."""
    blocked: tuple[str, ...] = ()
    """Names of the blocking areas ("ba1".."ba4") that are blocked at this instant."""
    areas: tuple[str, ...] = ()
    """Blocking-area name of each walker, parallel to `positions` (empty if unknown)."""


# --- navigation (producers: nav, assistant) --------------------------------------------------

COMMAND_LAG_PERIODS: int = 2
"""The lock-step protocol of a simulator run as fast as possible: the `CmdVel` that answers the
`Odom` closing control period ``k`` (stamped with that odometry's time) drives period
``k + COMMAND_LAG_PERIODS + 1``, so the simulator steps the next periods while the controller
computes, in parallel, and a controller sees that many of its commands still in flight (it
predicts the pose ahead to compensate). 2 periods of 50 ms is a real base's order of latency.
The simulator's `lag` and the navigation node's `command_delay` default to it."""


@dataclass(frozen=True, slots=True, kw_only=True)
class CmdVel:
    """Drive command for the differential-drive base (`cmd_vel`)."""

    SCHEMA: ClassVar[str] = "krr.cmd_vel/1"
    stamp: float
    """Time the command was issued, seconds."""
    v: float
    """Forward speed, m/s."""
    omega: float
    """Turn rate, rad/s, counter-clockwise positive."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Pose:
    """The localiser's (EKF) pose estimate (`pose`)."""

    SCHEMA: ClassVar[str] = "krr.pose/1"
    stamp: float
    """Time of the estimate, seconds."""
    x: float
    """World x, metres."""
    y: float
    """World y, metres."""
    theta: float
    """Heading, radians, counter-clockwise from +x, in (-pi, pi]."""
    cell: tuple[int, int]
    """Grid cell (x, y) containing (x, y)."""
    covariance: tuple[float, ...] = ZERO_COVARIANCE
    """3x3 covariance of (x, y, theta), row-major (m^2, m*rad, rad^2)."""
    nis: float | None = None
    """Normalised innovation squared of the last measurement update, if any (unitless)."""

    def __post_init__(self) -> None:
        _check_len("Pose.covariance", self.covariance, 9)


@dataclass(frozen=True, slots=True, kw_only=True)
class NavGoal:
    """Command: navigate to a named region or a cell (`nav/goal`)."""

    SCHEMA: ClassVar[str] = "krr.nav_goal/1"
    stamp: float
    """Time the goal was issued, seconds."""
    task_id: str
    """Identifier echoed in the matching `NavResult` and `MoveResult`s."""
    goal: str
    """Target region name ("shop", "room1".."room5"); "" when only `cell` is given."""
    cell: tuple[int, int] | None = None
    """Target cell (x, y); None means the region's anchor cell."""
    factors: Mapping[str, str] = field(default_factory=_empty)
    """Exogenous factor values in force, e.g. {"time": "morning"}."""
    max_steps: int = 200
    """Step budget (grid moves); exhausting it ends the task as TRUNCATED."""


@dataclass(frozen=True, slots=True, kw_only=True)
class MoveResult:
    """The outcome of one physically executed grid move (`nav/move`), what R-Max learns from."""

    SCHEMA: ClassVar[str] = "krr.move_result/1"
    stamp: float
    """Time the move ended, seconds."""
    task_id: str
    """The navigation task the move belongs to ("" for a stand-alone move)."""
    move: Move
    """The move commanded."""
    start: tuple[int, int]
    """Cell (x, y) the move started from."""
    end: tuple[int, int]
    """Cell (x, y) the robot ended in."""
    outcome: str
    """"intended", "veer_left", "veer_right" or "stay" (nav.outcomes.Outcome values)."""
    blocked: bool = False
    """True when a walker blocked the way (the robot stayed or backed off)."""
    duration: float = 0.0
    """Simulated seconds the move took."""


@dataclass(frozen=True, slots=True, kw_only=True)
class NavResult:
    """Result of a navigation task (`nav/result`)."""

    SCHEMA: ClassVar[str] = "krr.nav_result/1"
    stamp: float
    """Time the task ended, seconds."""
    task_id: str
    """The `NavGoal.task_id` this answers."""
    success: bool
    """True when the goal was reached."""
    steps: int
    """Grid moves executed."""
    cost: float
    """Accumulated navigation cost (the MDP's negative reward), unitless."""
    status: NavStatus
    """How the task ended."""
    message: str = ""
    """One line for a person, e.g. why it failed."""
    cell: tuple[int, int] | None = None
    """Cell (x, y) the robot ended in, if known."""


# --- dialog and tasks (producer: assistant) --------------------------------------------------


class Request(NamedTuple):
    """A delivery request <item, room, person> as knowledge-base symbols (nested, no schema).

    The one request type of every layer: the knowledge base lists these, the dialog serves
    one, the delivery drives to its room, and `TaskEvent` and `Belief` carry it. It is a named
    tuple, not a dataclass, because it *is* the ``(item, room, person)`` triple that the dialog
    indexes by slot (`speech.protocols.SLOTS` order), numpy tables are keyed by and JSON lines
    print as an array; on the bus it is an object with the three names.
    """

    item: str
    """Item symbol, e.g. "coke"."""
    room: str
    """Room symbol, e.g. "room2"."""
    person: str
    """Person symbol, e.g. "bob"."""

    def atom(self) -> str:
        """The P-log atom naming this request, ``req(item,room,person)``."""
        return f"req({self.item},{self.room},{self.person})"

    def __str__(self) -> str:
        """``<item,room,person>``, as the paper writes a request."""
        return f"<{self.item},{self.room},{self.person}>"


@dataclass(frozen=True, slots=True, kw_only=True)
class RequestProbability:
    """One joint request and its belief probability (nested in `Belief`)."""

    request: Request
    """The request."""
    probability: float
    """Belief probability in [0, 1]."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Belief:
    """The dialog manager's belief after a turn (`belief`)."""

    SCHEMA: ClassVar[str] = "krr.belief/1"
    stamp: float
    """Time, seconds."""
    task_id: str
    """The delivery this dialog belongs to."""
    turn: int
    """Dialog turn number, 0 before the first observation."""
    marginals: Mapping[str, Mapping[str, float]]
    """Slot ("item", "room", "person") -> value -> marginal probability."""
    top: tuple[RequestProbability, ...]
    """Most probable joint requests, most probable first."""
    entropy: float
    """Entropy of the joint belief, bits."""


@dataclass(frozen=True, slots=True, kw_only=True)
class DialogTurn:
    """One dialog turn: what was heard and what the robot did (`dialog`)."""

    SCHEMA: ClassVar[str] = "krr.dialog_turn/1"
    stamp: float
    """Time, seconds."""
    task_id: str
    """The delivery this dialog belongs to."""
    turn: int
    """Dialog turn number."""
    heard: str
    """Raw recognised text ("" when nothing was decoded)."""
    confidence: float
    """Recogniser confidence in [0, 1]."""
    observation: str
    """Observation kind: "values", "yes", "no" or "unknown" (speech.protocols.ObservationKind)."""
    action: str
    """The robot's next dialog action, e.g. "ask_item", "confirm_room2", "serve"."""
    utterance: str
    """The sentence the robot says next ("" when it says nothing)."""
    slots: Mapping[str, str] = field(default_factory=_empty)
    """Slot -> heard value (for a "values" observation)."""


class TaskState(enum.StrEnum):
    """Where a delivery is in its lifecycle (`assistant.delivery.lifecycle` moves it along).

    A `StrEnum`, so a state is its readable wire value wherever text meets it (console JSON
    lines, a test reading a monitor's output).
    """

    DIALOG = "dialog"
    """Identifying the request (the first dialog, or the second after a wrong delivery)."""
    SERVING = "serving"
    """The dialog served a request; the robot says what it will deliver."""
    NAVIGATING = "navigating"
    """Driving to the served room."""
    CONFIRMING = "confirming"
    """In the served room, asking whether the delivery is right."""
    RETURNING = "returning"
    """Driving back to the shop (to ask again, or after the outcome is decided)."""
    INTERRUPTED = "interrupted"
    """A leg was cut short (the simulator went away); waiting to drive it again."""
    DONE = "done"
    """Ended fulfilled."""
    FAILED = "failed"
    """Ended unfulfilled (a leg failed, or the redelivery was wrong too)."""
    CANCELLED = "cancelled"
    """The input ended before the dialog served anything."""


class TaskOutcome(enum.StrEnum):
    """How a delivery ended, once it has (a `StrEnum`, like `TaskState`)."""

    FULFILLED = "fulfilled"
    """The person confirmed the delivery."""
    NOT_FULFILLED = "not fulfilled"
    """A leg failed (trapped, out of steps, interrupted for good) or the redelivery was
    wrong too."""


@dataclass(frozen=True, slots=True, kw_only=True)
class TaskEvent:
    """A delivery entered a lifecycle state (`task`)."""

    SCHEMA: ClassVar[str] = "krr.task_event/1"
    stamp: float
    """Time, seconds."""
    task_id: str
    """The delivery ("-" for an event about none, e.g. the simulator stopping)."""
    state: TaskState
    """The lifecycle state entered."""
    request: Request | None = None
    """The request being served (None while still in dialog)."""
    progress: float = 0.0
    """Fraction of the delivery done, in [0, 1]."""
    outcome: TaskOutcome | None = None
    """How the delivery ended (set in the terminal states DONE and FAILED)."""
    message: str = ""
    """One line for a person."""


@dataclass(frozen=True, slots=True, kw_only=True)
class LearnedRate:
    """One learned navigation success rate (nested in `KnowledgeUpdate`)."""

    area: str
    """Area name, e.g. "ba2"."""
    success_rate: float
    """Estimated probability that a move through the area succeeds, in [0, 1]."""
    trials: int
    """Moves counted for this estimate."""
    factors: Mapping[str, str] = field(default_factory=_empty)
    """Exogenous factor values the rate is conditioned on, e.g. {"time": "morning"}."""


@dataclass(frozen=True, slots=True, kw_only=True)
class KnowledgeUpdate:
    """The knowledge base changed (`knowledge`)."""

    SCHEMA: ClassVar[str] = "krr.knowledge_update/1"
    stamp: float
    """Time, seconds."""
    version: int
    """Knowledge-base version after the update."""
    rates: tuple[LearnedRate, ...]
    """What was learned: success rates now in the knowledge base."""
    episodes: int = 0
    """Navigation episodes practised in total."""
    transitions: int = 0
    """(state, action, outcome) counts recorded in total."""
    message: str = ""
    """One line for a person."""


@dataclass(frozen=True, slots=True, kw_only=True)
class DeliveryRequest:
    """A text delivery request put on the bus by anyone (`request`)."""

    SCHEMA: ClassVar[str] = "krr.delivery_request/1"
    stamp: float
    """Time, seconds (the sender's clock)."""
    text: str
    """What the person said or typed, e.g. "a coke for bob to office two"."""
    request_id: str | None = None
    """Optional identifier echoed in replies."""
    sender: str = ""
    """Who sent it (free text, e.g. a user or program name)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class ErrorReply:
    """An answer to a bad message on a key (`request/error`)."""

    SCHEMA: ClassVar[str] = "krr.error_reply/1"
    stamp: float
    """Time, seconds."""
    about: str
    """The key the bad message arrived on."""
    message: str
    """One line naming the problem."""
    request_id: str | None = None
    """The request's identifier, when it could be read."""


#: Every message type with a schema, the codec's whole registry (explicit, not filled on import).
MESSAGE_TYPES: tuple[type, ...] = (
    Clock,
    Scan,
    Odom,
    Truth,
    Walkers,
    CmdVel,
    Pose,
    NavGoal,
    MoveResult,
    NavResult,
    Belief,
    DialogTurn,
    TaskEvent,
    KnowledgeUpdate,
    DeliveryRequest,
    ErrorReply,
)

Message: TypeAlias = (
    Clock
    | Scan
    | Odom
    | Truth
    | Walkers
    | CmdVel
    | Pose
    | NavGoal
    | MoveResult
    | NavResult
    | Belief
    | DialogTurn
    | TaskEvent
    | KnowledgeUpdate
    | DeliveryRequest
    | ErrorReply
)
"""Any message with a schema."""

"""The runtime on ROS 2 (``run --ros2``): the robot's topics, its presence, our state as messages.

* `Ros2RobotLink` is the navigation node's `nav.protocols.RobotLink` to a ROS 2 robot: it
  subscribes ``/scan`` (sensor_msgs/LaserScan) and ``/odom`` (nav_msgs/Odometry, turned into
  our increments by `bus.ros2.convert.OdomDiffer`) and publishes ``/cmd_vel``
  (geometry_msgs/Twist). Nothing goes over our ``sim/*`` keys.
* `entity_presence` follows the ROS graph: whether some entity of a kind on a topic (the
  robot's ``/odom`` publisher, a Nav2 ``send_goal`` service) holds its liveliness token. The
  runtime treats it as it treats ``alive/sim``: a robot that goes away interrupts the leg.
* `StateMirror` publishes the assistant's belief, dialog turns and task events as
  ``krr_assistant_msgs`` messages (`assistant.runtime.settings.Ros2Topics`: ``/krr/belief``,
  ``/krr/dialog``, ``/krr/task`` by default).
"""

from __future__ import annotations

from collections.abc import AsyncIterator, Callable

from assistant.runtime.nav2legs import NAVIGATE_TO_POSE
from assistant.runtime.settings import NavKind, Ros2Topics, RunSettings
from bus.messages import Belief, CmdVel, DialogTurn, Odom, Scan, TaskEvent
from bus.protocols import WireBus
from bus.ros2.action import ActionClient
from bus.ros2.convert import (
    BELIEF,
    DIALOG_TURN,
    LASER_SCAN,
    ODOMETRY,
    TASK_EVENT,
    TWIST,
    OdomDiffer,
    belief_of,
    dialog_turn_of,
    scan_of,
    seconds,
    task_event_of,
    twist_of,
)
from bus.ros2.node import Ros2Node, Ros2Publisher, Ros2Subscription
from bus.ros2.wire import (
    DEFAULT_QOS,
    LIVELINESS_ROOT,
    SENSOR_QOS,
    EntityKind,
    KeyStyle,
    parse_entity_token,
)

NODE_NAME = "krr_assistant"
"""The runtime's ROS 2 node."""

MAX_ODOM_GAP_S = 1.0
"""An odometry message further than this after the previous one starts the increments afresh
(the robot restarted, or its clock jumped): no increment spans it."""


class Ros2RobotLink:
    """A ROS 2 robot as the navigation node's `nav.protocols.RobotLink`.

    Stamps are the robot's header stamps (its clock: the wall clock in real time), so a sweep
    pairs with the odometry of its period. The first odometry message, and the first after a
    gap of `MAX_ODOM_GAP_S` or a stamp going back, gives no increment: `reset` does the same
    when the robot reappears.
    """

    def __init__(self, node: Ros2Node, topics: Ros2Topics) -> None:
        self.node = node
        self.topics = topics
        self._differ = OdomDiffer()
        self._odom: Ros2Subscription | None = None
        self._scan: Ros2Subscription | None = None
        self._cmd: Ros2Publisher | None = None
        self.commands = 0

    async def start(self) -> Ros2RobotLink:
        """Declare the subscriptions and the publisher (announced in the ROS graph)."""
        self._odom = await self.node.subscription(self.topics.odom, ODOMETRY, DEFAULT_QOS)
        self._scan = await self.node.subscription(self.topics.scan, LASER_SCAN, SENSOR_QOS,
                                                  maxsize=8)
        self._cmd = await self.node.publisher(self.topics.cmd_vel, TWIST, DEFAULT_QOS)
        return self

    def reset(self) -> None:
        """Forget the last odometry pose (the robot came back: its odometry may restart)."""
        self._differ = OdomDiffer()

    async def odom(self) -> Odom:
        """The next increment of the robot's odometry (EOFError once closed)."""
        if self._odom is None:
            raise RuntimeError("Ros2RobotLink.start first")
        while True:
            msg = (await self._odom.recv()).message
            inc = self._differ.increment(msg)
            if inc is None:
                continue
            if not 0.0 < inc.dt <= MAX_ODOM_GAP_S:
                self.reset()
                self._differ.increment(msg)
                continue
            return inc

    def scans(self) -> list[Scan]:
        """The sweeps that have arrived, stamped with their headers' time."""
        if self._scan is None:
            return []
        return [scan_of(m.message, seconds(m.message["header"]["stamp"]))
                for m in self._scan.take_ready()]

    async def command(self, cmd: CmdVel) -> None:
        """Publish on ``/cmd_vel`` (a Twist carries no stamp: the robot drives it on arrival)."""
        if self._cmd is not None:
            self._cmd.publish(twist_of(cmd))
            self.commands += 1

    async def close(self) -> None:
        """Nothing of its own: the node closes its entities."""


async def entity_presence(bus: WireBus, domain: int, kind: EntityKind, topic: str
                          ) -> AsyncIterator[bool]:
    """Yield True when some entity of `kind` on `topic` appears, False when the last one goes.

    Watches ``@ros2_lv/<domain>/**`` (tokens already alive first), matching the token's kind
    and topic chunk (``/odom`` is ``%odom`` there).
    """
    watch = bus.watch_liveliness(f"{LIVELINESS_ROOT}/{domain}/**", history=True)
    alive: set[str] = set()
    try:
        async for event in watch:
            tok = parse_entity_token(event.key)
            if tok is None or tok.kind is not kind or tok.topic != topic:
                continue
            was = bool(alive)
            (alive.add if event.alive else alive.discard)(event.key)
            if bool(alive) != was:
                yield bool(alive)
    finally:
        await watch.close()


class StateMirror:
    """The assistant's own state on ROS 2: belief, dialog turns, task events."""

    def __init__(self, node: Ros2Node, topics: Ros2Topics) -> None:
        self.node = node
        self.topics = topics
        self._belief: Ros2Publisher | None = None
        self._dialog: Ros2Publisher | None = None
        self._task: Ros2Publisher | None = None

    async def start(self) -> StateMirror:
        """Declare the three publishers."""
        t, n = self.topics, self.node
        self._belief = await n.publisher(t.belief, BELIEF, DEFAULT_QOS)
        self._dialog = await n.publisher(t.dialog, DIALOG_TURN, DEFAULT_QOS)
        self._task = await n.publisher(t.task, TASK_EVENT, DEFAULT_QOS)
        return self

    def __call__(self, msg: Belief | DialogTurn | TaskEvent) -> None:
        """Publish one of our messages as its ROS 2 counterpart (after `start`)."""
        if isinstance(msg, Belief) and self._belief is not None:
            self._belief.publish(belief_of(msg))
        elif isinstance(msg, DialogTurn) and self._dialog is not None:
            self._dialog.publish(dialog_turn_of(msg))
        elif isinstance(msg, TaskEvent) and self._task is not None:
            self._task.publish(task_event_of(msg))


class Ros2Side:
    """The runtime's ROS 2 node and what hangs off it (``run --ros2``, ``--nav nav2``)."""

    def __init__(self, bus: WireBus, settings: RunSettings, log: Callable[[str], None]) -> None:
        ros = settings.ros2
        self.bus = bus
        self.domain = ros.domain
        self.style = ros.keys
        self.topics = settings.topics
        self.node = Ros2Node(bus, NODE_NAME, domain=ros.domain, style=ros.keys, log=log)
        self.mirror = StateMirror(self.node, self.topics)
        self.link: Ros2RobotLink | None = None
        self.action: ActionClient | None = None
        if settings.nav is NavKind.NAV2:
            self.action = ActionClient(self.node, self.topics.nav2_action, NAVIGATE_TO_POSE)
        else:
            self.link = Ros2RobotLink(self.node, self.topics)

    @property
    def what(self) -> str:
        """What the runtime waits for, as a person reads it."""
        if self.action is not None:
            return f"Nav2 (the {self.topics.nav2_action} action server)"
        return f"the ROS 2 robot (the publisher of {self.topics.odom})"

    async def start(self) -> None:
        """Announce the node and its entities."""
        await self.node.start()
        await self.mirror.start()
        if self.link is not None:
            await self.link.start()
        if self.action is not None:
            await self.action.start()

    async def presence(self) -> AsyncIterator[bool]:
        """Whether the robot (or Nav2) is there, on every change (see `entity_presence`).

        zenoh-bridge-ros2dds's keys carry no ROS graph: the robot is taken as there.
        """
        if self.style is KeyStyle.BRIDGE:
            yield True
            return
        if self.action is not None:
            kind, topic = EntityKind.SERVICE, self.topics.nav2_action + "/_action/send_goal"
        else:
            kind, topic = EntityKind.PUBLISHER, self.topics.odom
        async for alive in entity_presence(self.bus, self.domain, kind, topic):
            yield alive

    async def close(self) -> None:
        """Withdraw the node and everything on it."""
        if self.action is not None:
            await self.action.close()
        await self.node.close()

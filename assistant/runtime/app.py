"""The runtime's composition: one TaskGroup, named tasks, one shutdown path.

Tasks (all in one asyncio TaskGroup; blocking work — plingo, solving, decoding, synthesis, the
idle learner — runs in threads):

* ``sim-watch``: follows the simulator's liveliness token (``alive/sim``), or with ``--ros2``
  the ROS 2 robot's (its ``/odom`` publisher's) or Nav2's (`assistant.runtime.ros2`);
* ``nav``: the navigation stack (EKF, executor, navigator) serving ``nav/goal`` on the bus,
  steering our simulator over its keys or a ROS 2 robot over its topics (not with
  ``--nav nav2``: each leg is then a Nav2 goal, `assistant.runtime.nav2legs`);
* ``bus-requests``: validates text requests arriving on ``request`` (bad ones get an
  `ErrorReply` on ``request/error``) and queues them;
* ``idle-learning``: `IdleLearning` runs learning sessions in a thread while the robot is idle
  and reports each end as a `SessionEnded` event;
* ``fold-learning``: takes each learning session's end, solves the next dialog policy in a
  thread if the knowledge base's version moved (`RobotKnowledge.solve_next`), publishes the
  update and, if the robot is still idle, starts the next session;
* ``main``: waits for whichever comes first of a request (typed line, bus request, the next
  recorded delivery) or the stop event. A request cuts learning short (`IdleLearning.cut`: the
  learner writes what it has in its thread) and the delivery starts at once with the policy
  the robot has; `fold-learning` folds the cut session into the next policy beside the dialog,
  and announces it only after the robot's first line. Between deliveries, and only there, the
  main loop adopts the newest solved policy (`RobotKnowledge.adopt`), so a dialog never
  changes policy half-way and no request waits for learning or for a re-solve.

Shutdown: the end of input, Ctrl-C or a fatal error sets one stop event; the navigation node
stops, the simulator child gets SIGINT (SIGKILL after a grace period), the bus closes.
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import time
from collections.abc import AsyncIterator, Awaitable, Callable
from typing import Any

from assistant.runtime.console import Console, LineSource
from assistant.runtime.gridnav import GridLegs
from assistant.runtime.knowledge import RobotKnowledge, learned_rates
from assistant.runtime.learning import FIRST_EPISODES, IdleLearning, SessionEnd, SessionEnded
from assistant.runtime.nav2legs import Nav2Legs
from assistant.runtime.navigation import BusNavigation, SimWatch
from assistant.runtime.publish import RuntimePublisher
from assistant.runtime.ros2 import Ros2Side
from assistant.runtime.session import DeliverySession, Listener
from assistant.runtime.settings import InputMode, RunSettings, SimKind
from assistant.runtime.simproc import SimulatorProcess
from assistant.runtime.waits import (
    Heard,
    Incoming,
    Source,
    Stopped,
    Waited,
    stopped,
    tagged,
)
from assistant.runtime.wiring import build_nav_stack, relocalise_at_shop, sim_argv
from assistant.seeds import Streams
from bus.errors import BadInputError, PayloadError
from bus.keys import Keys
from bus.messages import COMMAND_LAG_PERIODS, DeliveryRequest, ErrorReply, TaskState
from bus.protocols import BadPayload, Transport, WireBus
from nav.navigator import NavStack
from nav.node import run_nav_node
from reasoning.protocols import Learner
from speech.protocols import ObservationKind, Recognition

IDLE_GRACE_S = 0.5
"""Seconds without input before idle-time learning starts."""


class Runtime:
    """`krr-assistant run`: see the module docstring."""

    def __init__(self, settings: RunSettings, bus: Transport, knowledge: RobotKnowledge,
                 streams: Streams, console: Console, lines: LineSource | None,
                 listener: Listener, say: Callable[[str], Any],
                 openings: Callable[[], Awaitable[Recognition | None]] | None = None,
                 learning: IdleLearning | None = None, first_practice: Learner | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.settings = settings
        self.bus = bus
        self.knowledge = knowledge
        self.learning = learning
        """Idle learning (None: ``--no-learn``)."""
        self.first_practice = first_practice
        """The learner of the first practice, run when nothing is learned yet."""
        self.console = console
        self.lines = lines
        self.listener = listener
        self._say = say
        self.openings = openings
        """Audio runs: an async callable giving the next opening recognition (None: done)."""
        self.keys = Keys(settings.robot)
        self.clock = clock
        self.publisher = RuntimePublisher(bus, self.keys, clock)
        self.navigation: BusNavigation | GridLegs | Nav2Legs
        self.stack: NavStack | None = None
        """The navigation stack of pybullet and ROS 2 runs (built when the run starts)."""
        self.ros: Ros2Side | None = None
        """The ROS 2 side of ``--ros2`` runs."""
        if settings.ros2.enabled:
            if not isinstance(bus, WireBus):
                raise BadInputError("--ros2 needs the zenoh bus (rmw_zenoh's wire format)")
            self.ros = Ros2Side(bus, settings, console.warn)
            self.publisher.mirror = self.ros.mirror
        if self.ros is not None and self.ros.action is not None:
            self.navigation = Nav2Legs(self.ros.action, knowledge.office, bus, self.keys, clock)
            self.sim_watch = self.navigation.sim
        elif settings.sim is SimKind.GRID:
            self.navigation = GridLegs(knowledge.office, knowledge.policy_for, bus, self.keys,
                                       streams.grid, clock)
            self.sim_watch = self.navigation.sim
        else:
            self.sim_watch = SimWatch()
            self.navigation = BusNavigation(bus, self.keys, self.sim_watch, clock,
                                            robot="simulator" if self.ros is None else "robot")
        self.sim: SimulatorProcess | None = None
        self.stop = asyncio.Event()
        self.queue: asyncio.Queue[Incoming] = asyncio.Queue(maxsize=16)
        self._ids = itertools.count(1)
        self._idle = False
        """True from `IDLE_GRACE_S` after the last delivery until the next request."""
        self._solving = False
        """True while `fold-learning` solves the next policy (no learning session starts)."""
        self._spoke = asyncio.Event()
        """Set by the robot's first line of each delivery (and between deliveries)."""
        self._spoke.set()
        if learning is not None:
            learning.on_start = self._learning_started

    async def say(self, text: str) -> None:
        """Print and speak one robot sentence (speech runs off the loop)."""
        self.console.robot(text)
        self._spoke.set()
        result = self._say(text)
        if asyncio.iscoroutine(result):
            await result

    # --- tasks ---------------------------------------------------------------------------

    async def _presence(self) -> AsyncIterator[bool]:
        """The robot's comings and goings: ``alive/sim``, or the ROS 2 graph's (`Ros2Side`)."""
        if self.ros is not None:
            async for alive in self.ros.presence():
                yield alive
            return
        watch = self.bus.watch_liveliness(self.keys.alive("sim"), history=True)
        try:
            async for event in watch:
                yield event.alive
        finally:
            await watch.close()

    async def _watch_sim(self) -> None:
        gone = ("the simulator stopped" if self.ros is None
                else f"{self.ros.what} went away")
        async for alive in self._presence():
            was_alive = self.sim_watch.alive.is_set()
            self.sim_watch.set(alive)
            if alive and not was_alive and self.stack is not None:
                if self.ros is not None and self.ros.link is not None:
                    self.ros.link.reset()
                relocalise_at_shop(self.stack, self.knowledge.office)
            elif not alive and was_alive:
                self.console.warn(f"{gone} (liveliness token gone)")
                await self.publisher.task("-", TaskState.INTERRUPTED,
                                          message="simulator stopped" if self.ros is None
                                          else "robot went away")
                await self._respawn_sim()

    async def _respawn_sim(self) -> None:
        if self.sim is None or self.stop.is_set():
            return
        await self.sim.stop(0.2)
        self.console.info("restarting the simulator")
        await self.sim.start()
        self.console.event("sim", f"  [simulator restarted, pid {self.sim.pid}]",
                           pid=self.sim.pid)

    async def _bus_requests(self) -> None:
        sub = self.bus.subscribe(self.keys.request, expected=DeliveryRequest, maxsize=16)
        try:
            async for _key, msg in sub:
                await self._take_bus_request(msg)
        finally:
            await sub.close()

    async def _take_bus_request(self, msg: DeliveryRequest | BadPayload | Any) -> None:
        if isinstance(msg, BadPayload):
            await self._reject(f"bad request payload: {msg.error}", None)
            return
        if not isinstance(msg, DeliveryRequest):  # pragma: no cover - typed subscription
            return
        rec = self.knowledge.recognize_text(msg.text)
        if rec.observation.kind is not ObservationKind.VALUES:
            await self._reject(f"request not understood: {msg.text[:80]!r}", msg.request_id)
            return
        try:
            self.queue.put_nowait(Incoming(rec, Source.BUS))
        except asyncio.QueueFull:
            await self._reject("too many requests waiting; try again later", msg.request_id)

    async def _reject(self, message: str, request_id: str | None) -> None:
        self.console.warn(message)
        try:
            await self.bus.publish(self.keys.request_error, ErrorReply(
                stamp=self.clock(), about=self.keys.request, message=message,
                request_id=request_id))
        except PayloadError as exc:  # pragma: no cover - our own message
            self.console.warn(f"cannot reply: {exc}")

    async def _next_incoming(self) -> Incoming | None:
        """The next request from any source (None when the input has ended or on stop)."""
        while True:
            if not self.queue.empty():  # a bus request already waiting goes first
                return self.queue.get_nowait()
            woken = await self._finished(self._waits())
            done, incoming = await self._take(woken[0])
            if done:
                return incoming

    async def _take(self, woke: Incoming | Heard | Stopped) -> tuple[bool, Incoming | None]:
        """Whether the wait is over, and the request if one came."""
        if isinstance(woke, Stopped):
            return True, None
        if isinstance(woke, Incoming):
            return True, woke
        if woke.said is None:  # end of typed input or of the recorded deliveries
            return True, None
        rec = (woke.said if isinstance(woke.said, Recognition)
               else self.knowledge.recognize_text(woke.said))
        if rec.observation.kind is ObservationKind.VALUES:
            return True, Incoming(rec, woke.source)
        if not (isinstance(woke.said, str) and not woke.said.strip()):
            await self.say("Sorry, I did not understand. Please tell me what to deliver, "
                           "for example: a coke for Bob to office two.")
        return False, None

    def _waits(self) -> dict[str, Awaitable[Waited]]:
        """What the robot waits on between deliveries, by task name."""
        waits: dict[str, Awaitable[Waited]] = {"wait-bus": self.queue.get()}
        if self.openings is not None:
            waits["wait-opening"] = tagged(self.openings(), Source.AUDIO)
        elif self.lines is not None:
            waits["wait-line"] = tagged(self.lines.get(), Source.CONSOLE)
        waits["wait-stop"] = stopped(self.stop)
        return waits

    @staticmethod
    async def _finished(waits: dict[str, Awaitable[Waited]]) -> list[Waited]:
        """The results of the waits that end first, in the order of `waits`.

        The others are cancelled; their queues keep what they had not yet handed over.
        """
        tasks = [asyncio.ensure_future(w) for w in waits.values()]
        for task, name in zip(tasks, waits, strict=True):
            task.set_name(name)
        try:
            await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
        finally:
            for task in tasks:
                if not task.done():
                    task.cancel()
                    with contextlib.suppress(asyncio.CancelledError):
                        await task
        return [t.result() for t in tasks if t.done() and not t.cancelled()]

    def _learning_started(self) -> None:
        self.console.event("learning", "", state="started",
                           kb_version=self.knowledge.kb.version)

    def _became_idle(self) -> None:
        """`IDLE_GRACE_S` without input: learn, unless a re-solve is still running."""
        self._idle = True
        if self.learning is not None and not self._solving:
            self.learning.start()

    async def _fold_learning(self) -> None:
        """Task body: fold each learning session's end into the next policy, off the loop."""
        assert self.learning is not None
        while True:
            ended = await self.learning.events.get()
            if ended.end is SessionEnd.INTERRUPTED:
                await self._spoke.wait()  # the person hears the robot first
            self._solving = True
            try:
                await self._learned(ended)
            finally:
                self._solving = False
            if self._idle and not self.stop.is_set():  # still idle: the next session
                self.learning.start()

    async def _learned(self, ended: SessionEnded) -> None:
        """A learning session ended: solve the next policy if the knowledge moved, say so."""
        changed = await asyncio.to_thread(self.knowledge.solve_next)
        report, kb = ended.report, self.knowledge.kb
        message = (f"idle learning {report.ended} after {len(report.episodes)} episodes "
                   f"({ended.episodes} in all); knowledge base v{kb.version}"
                   + ("; dialog policy re-solved" if changed else ""))
        self.console.progress(message, ended=ended.end.value, episodes=ended.episodes,
                              kb_version=kb.version, resolved=changed, finished=ended.finished)
        await self.publisher.knowledge(kb.version, learned_rates(kb.learned()), ended.episodes,
                                       ended.steps, message)

    async def _practise_first(self) -> None:
        """Practise first when nothing is learned yet (see `learning.FIRST_EPISODES`)."""
        if (self.learning is None or self.first_practice is None
                or self.knowledge.kb.learned().table()):
            return
        self.console.info(f"nothing learned yet: practising {FIRST_EPISODES} navigation "
                          "episodes first (R-Max in the grid simulator)")
        ended = await self.learning.practise(self.first_practice)
        await asyncio.to_thread(self.knowledge.rebuild_policy)
        self.console.info(f"learned from {len(ended.report.episodes)} episodes; knowledge"
                          f" base v{ended.report.version}", kb_version=ended.report.version)

    async def _main(self) -> None:
        try:
            if not await self._wait_sim():
                return
            await self.navigation.start()
            await self._practise_first()
            self.console.info("ready: type a delivery request (Ctrl-D to quit)"
                              if self.settings.input is InputMode.TEXT else "ready")
            loop = asyncio.get_running_loop()
            while not self.stop.is_set():
                # Learn only when really idle: scripted input never waits, so it never learns.
                idle = loop.call_later(IDLE_GRACE_S, self._became_idle)
                incoming = await self._next_incoming()
                idle.cancel()
                self._idle = False
                if self.learning is not None:
                    self._spoke.clear()
                    self.learning.cut()  # its end is folded by `fold-learning`, not awaited
                if incoming is None:
                    break
                self.knowledge.adopt()  # the newest solved policy, between deliveries only
                task_id = f"d{next(self._ids)}"
                self.console.info(f"delivery {task_id} ({incoming.source.value})",
                                  policy_version=self.knowledge.policy_version)
                session = DeliverySession(task_id, self.knowledge.policy, self.listener,
                                          self.navigation, self.publisher, self.console,
                                          self.say, channel=self.knowledge.params)
                outcome = await session.run(incoming.recognition)
                self.console.event(
                    "outcome", f"  [delivery {task_id}: {outcome.state}, "
                    f"{outcome.questions} question{'' if outcome.questions == 1 else 's'}, "
                    f"QA cost {outcome.qa_cost:.1f}]",
                    task_id=task_id, state=outcome.state, fulfilled=outcome.fulfilled,
                    served=outcome.served, questions=outcome.questions,
                    qa_cost=outcome.qa_cost)
                self._spoke.set()  # a delivery that said nothing still lets folding go on
        finally:
            self.stop.set()

    async def _wait_sim(self) -> bool:
        try:
            await asyncio.wait_for(self.sim_watch.alive.wait(), self.settings.sim_timeout_s)
        except TimeoutError:
            wait = f"{self.settings.sim_timeout_s:.0f} s"
            if self.ros is not None:
                self.console.warn(f"no sign of {self.ros.what} in ROS domain "
                                  f"{self.settings.ros2.domain} after {wait}")
            else:
                self.console.warn(f"no simulator on the bus after {wait} (start one with "
                                  "`krr-assistant sim`, or drop --no-sim)")
            return False
        return True

    async def run(self) -> int:
        """Run until the input ends or `stop` is set; 0 on a clean end."""
        bullet = self.settings.sim is SimKind.BULLET
        own_nav = bullet and not (self.ros is not None and self.ros.action is not None)
        if self.ros is not None:
            await self.ros.start()
        if bullet and self.settings.spawn_sim:
            self.sim = SimulatorProcess(sim_argv(self.settings))
        tasks: list[asyncio.Task[Any]] = []
        try:
            async with asyncio.TaskGroup() as tg:
                if bullet:
                    tasks.append(tg.create_task(self._watch_sim(), name="sim-watch"))
                if own_nav:
                    self.stack = build_nav_stack(self.knowledge.office,
                                                 self.knowledge.policy_for)
                    link = self.ros.link if self.ros is not None else None
                    delay = self.settings.command_delay
                    if delay is None:  # a ROS 2 base drives each Twist as it arrives
                        delay = COMMAND_LAG_PERIODS if link is None else 0
                    tasks.append(tg.create_task(
                        run_nav_node(self.bus, self.keys, self.stack, self.stop,
                                     command_delay=delay, robot=link), name="nav"))
                tasks.append(tg.create_task(self._bus_requests(), name="bus-requests"))
                fold: asyncio.Task[None] | None = None
                if self.learning is not None:
                    tasks.append(tg.create_task(self.learning.run(), name="idle-learning"))
                    fold = tg.create_task(self._fold_learning(), name="fold-learning")
                    tasks.append(fold)
                if self.sim is not None:
                    await self.sim.start()
                    self.console.event("sim", f"  [simulator started, pid {self.sim.pid}]",
                                       pid=self.sim.pid)
                tasks.append(tg.create_task(self._main(), name="main"))
                await self.stop.wait()
                if fold is not None:  # `interrupt` below takes the last end itself
                    fold.cancel()
                    with contextlib.suppress(asyncio.CancelledError):
                        await fold
                if self.learning is not None:
                    await self.learning.interrupt()  # the learner writes back before we go
                await self.navigation.close()
                for task in tasks:
                    task.cancel()
        finally:
            self.stop.set()
            if self.sim is not None:
                await self.sim.stop()
            if self.ros is not None:
                await self.ros.close()
        return 0

"""The runtime's composition: one TaskGroup, named tasks, one shutdown path.

Tasks (all in one asyncio TaskGroup; blocking work — plingo, solving, decoding, synthesis, the
idle learner — runs in threads):

* ``sim-watch``: follows the simulator's liveliness token (``alive/sim``);
* ``nav``: the navigation stack (EKF, executor, navigator) serving ``nav/goal`` on the bus;
* ``bus-requests``: validates text requests arriving on ``request`` (bad ones get an
  `ErrorReply` on ``request/error``) and queues them;
* ``main``: waits for a request (typed line, bus request, or the next recorded delivery) while
  idle learning runs; a request interrupts learning, the knowledge base and the dialog policy
  are rebuilt if learning changed them, and the delivery session runs to its end.

Shutdown: the end of input, Ctrl-C or a fatal error sets one stop event; the navigation node
stops, the simulator child gets SIGINT (SIGKILL after a grace period), the bus closes.
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from assistant.runtime.console import Console, LineSource
from assistant.runtime.gridnav import GridLegs
from assistant.runtime.navigation import BusNavigation, SimWatch
from assistant.runtime.publish import RuntimePublisher
from assistant.runtime.session import DeliverySession, Listener
from assistant.runtime.settings import RunSettings
from assistant.runtime.simproc import SimulatorProcess
from assistant.runtime.wiring import Brain, build_nav_stack, sim_argv
from bus.errors import PayloadError
from bus.keys import Keys
from bus.messages import DeliveryRequest, ErrorReply, TaskState
from bus.protocols import BadPayload, Transport
from nav.navigator import run_nav_node
from speech.protocols import ObservationKind, Recognition

FIRST_EPISODES = 300
"""Episodes a robot with an empty knowledge base practises before its first delivery."""

IDLE_GRACE_S = 0.5
"""Seconds without input before idle-time learning starts."""


@dataclass(frozen=True, slots=True)
class Incoming:
    """A delivery request waiting to be served: its opening recognition and where it came from."""

    recognition: Recognition
    source: str


class Runtime:
    """`krr-assistant run`: see the module docstring."""

    def __init__(self, settings: RunSettings, bus: Transport, brain: Brain, console: Console,
                 lines: LineSource | None, listener: Listener, say: Callable[[str], Any],
                 openings: Callable[[], Any] | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.settings = settings
        self.bus = bus
        self.brain = brain
        self.console = console
        self.lines = lines
        self.listener = listener
        self._say = say
        self.openings = openings
        """Audio runs: an async callable giving the next opening recognition (None: done)."""
        self.keys = Keys(settings.robot)
        self.clock = clock
        self.publisher = RuntimePublisher(bus, self.keys, clock)
        self.navigation: BusNavigation | GridLegs
        if settings.sim == "grid":
            self.navigation = GridLegs(brain.office, brain.policy_for, bus, self.keys,
                                       np.random.default_rng(settings.common.seed + 1), clock)
            self.sim_watch = self.navigation.sim
        else:
            self.sim_watch = SimWatch()
            self.navigation = BusNavigation(bus, self.keys, self.sim_watch, clock)
        self.sim: SimulatorProcess | None = None
        self.stop = asyncio.Event()
        self.queue: asyncio.Queue[Incoming] = asyncio.Queue(maxsize=16)
        self._ids = itertools.count(1)

    async def say(self, text: str) -> None:
        """Print and speak one robot sentence (speech runs off the loop)."""
        self.console.robot(text)
        result = self._say(text)
        if asyncio.iscoroutine(result):
            await result

    # --- tasks ---------------------------------------------------------------------------

    async def _watch_sim(self) -> None:
        watch = self.bus.watch_liveliness(self.keys.alive("sim"), history=True)
        try:
            async for event in watch:
                was_alive = self.sim_watch.alive.is_set()
                self.sim_watch.set(event.alive)
                if event.alive and not was_alive:
                    self.brain.on_sim_back()
                elif not event.alive and was_alive:
                    self.console.warn("the simulator stopped (liveliness token gone)")
                    await self.publisher.task("-", TaskState.INTERRUPTED,
                                              message="simulator stopped")
                    await self._respawn_sim()
        finally:
            await watch.close()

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
        rec = self.brain.recognize_text(msg.text)
        if rec.observation.kind is not ObservationKind.VALUES:
            await self._reject(f"request not understood: {msg.text[:80]!r}", msg.request_id)
            return
        try:
            self.queue.put_nowait(Incoming(rec, "bus"))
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
        """The next request from any source (None when the input has ended)."""
        while True:
            if not self.queue.empty():
                return self.queue.get_nowait()
            waits: dict[asyncio.Task[Any], str] = {
                asyncio.create_task(self.queue.get(), name="wait-bus"): "bus"}
            if self.openings is not None:
                waits[asyncio.create_task(self.openings(), name="wait-opening")] = "audio"
            elif self.lines is not None:
                waits[asyncio.create_task(self.lines.get(), name="wait-line")] = "console"
            waits[asyncio.create_task(self.stop.wait(), name="wait-stop")] = "stop"
            if self.brain.learner is not None and not self.brain.learning_done.is_set():
                waits[asyncio.create_task(self.brain.learning_done.wait(),
                                          name="wait-learned")] = "learned"
            done, pending = await asyncio.wait(waits, return_when=asyncio.FIRST_COMPLETED)
            for task in pending:
                task.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await task
            task = next(iter(done))
            source = waits[task]
            result = task.result()
            if source == "stop":
                return None
            if source == "learned":  # a learning session ended: report it, start the next one
                await self.brain.stop_learning(self.publisher, self.console)
                self.brain.start_learning()
                continue
            if source == "bus":
                return result  # type: ignore[no-any-return]
            if result is None:  # end of typed input or of the recorded deliveries
                return None
            rec = result if isinstance(result, Recognition) else self.brain.recognize_text(result)
            if rec.observation.kind is ObservationKind.VALUES:
                return Incoming(rec, source)
            if isinstance(result, str) and not result.strip():
                continue
            await self.say("Sorry, I did not understand. Please tell me what to deliver, "
                           "for example: a coke for Bob to office two.")

    async def _main(self) -> None:
        try:
            if not await self._wait_sim():
                return
            await self.navigation.start()
            if self.brain.learner is not None and not self.brain.kb.learned().table():
                self.console.info(f"nothing learned yet: practising {FIRST_EPISODES} navigation "
                                  "episodes first (R-Max in the grid simulator)")
                report = await asyncio.to_thread(self.brain.learn_first, FIRST_EPISODES)
                if report is not None:
                    self.console.info(f"learned from {len(report.episodes)} episodes; knowledge"
                                      f" base v{report.version}")
            self.console.info("ready: type a delivery request (Ctrl-D to quit)"
                              if self.settings.input == "text" else "ready")
            loop = asyncio.get_running_loop()
            while not self.stop.is_set():
                # Learn only when really idle: scripted input never waits, so it never learns.
                idle = loop.call_later(IDLE_GRACE_S, self.brain.start_learning)
                incoming = await self._next_incoming()
                idle.cancel()
                await self.brain.stop_learning(self.publisher, self.console)
                if incoming is None:
                    break
                task_id = f"d{next(self._ids)}"
                self.console.info(f"delivery {task_id} ({incoming.source})")
                session = DeliverySession(task_id, self.brain.policy, self.listener,
                                          self.navigation, self.publisher, self.console,
                                          self.say)
                outcome = await session.run(incoming.recognition)
                self.console.event(
                    "outcome", f"  [delivery {task_id}: {outcome.state}, "
                    f"{outcome.questions} question{'' if outcome.questions == 1 else 's'}, "
                    f"QA cost {outcome.qa_cost:.1f}]",
                    task_id=task_id, state=outcome.state, fulfilled=outcome.fulfilled,
                    served=outcome.served, questions=outcome.questions,
                    qa_cost=outcome.qa_cost)
        finally:
            self.stop.set()

    async def _wait_sim(self) -> bool:
        try:
            await asyncio.wait_for(self.sim_watch.alive.wait(), self.settings.sim_timeout_s)
        except TimeoutError:
            self.console.warn(f"no simulator on the bus after {self.settings.sim_timeout_s:.0f} s"
                              " (start one with `krr-assistant sim`, or drop --no-sim)")
            return False
        return True

    async def run(self) -> int:
        """Run until the input ends or `stop` is set; 0 on a clean end."""
        bullet = self.settings.sim == "bullet"
        if bullet and self.settings.spawn_sim:
            self.sim = SimulatorProcess(sim_argv(self.settings))
        tasks: list[asyncio.Task[Any]] = []
        try:
            async with asyncio.TaskGroup() as tg:
                if bullet:
                    stack = build_nav_stack(self.brain)
                    tasks.append(tg.create_task(self._watch_sim(), name="sim-watch"))
                    tasks.append(tg.create_task(
                        run_nav_node(self.bus, self.keys, stack, self.stop), name="nav"))
                tasks.append(tg.create_task(self._bus_requests(), name="bus-requests"))
                if self.sim is not None:
                    await self.sim.start()
                    self.console.event("sim", f"  [simulator started, pid {self.sim.pid}]",
                                       pid=self.sim.pid)
                tasks.append(tg.create_task(self._main(), name="main"))
                await self.stop.wait()
                await self.brain.stop_learning(None, None)
                await self.navigation.close()
                for task in tasks:
                    task.cancel()
        finally:
            self.stop.set()
            if self.sim is not None:
                await self.sim.stop()
        return 0


"""Idle learning as a task of the runtime: learning sessions in a thread, typed events out.

`IdleLearning.run` is the body of the ``idle-learning`` task in the runtime's TaskGroup. It
waits until the main loop says the robot is idle (`start`), runs one session of the learner
(`reasoning.protocols.Learner`, R-Max practice in the grid simulator) with `asyncio.to_thread`,
and puts a `SessionEnded` on `events` when the session ends: by itself (its episode budget,
converged) or because the runtime called `cut` for a request (or `interrupt` at shutdown). The
learner writes what it learned back to the knowledge base in every case. The next session starts
only when the runtime calls `start` again, after it has folded the end into the next dialog
policy (a re-solve off the loop, `app.Runtime._fold_learning`), so learning and re-solving
never run at the same time. A request does not wait for any of it: `cut` tells the running
session to stop and returns at once; the session's end arrives on `events` like any other and
is folded beside the dialog.

The knowledge itself (knowledge base, policies) lives in `assistant.runtime.knowledge`; this
module only decides when the learner runs and says what happened.
"""

from __future__ import annotations

import asyncio
import enum
import threading
from collections.abc import Callable
from dataclasses import dataclass

from reasoning.learning import LearnReport
from reasoning.protocols import Learner

FIRST_EPISODES = 300
"""Episodes a robot with an empty knowledge base practises before its first delivery: with
nothing learned every navigation context is unknown (uniform outcomes in P-log), every delivery
looks hopeless and the dialog policy has nothing to weigh, so a fresh robot practises first, as
the paper's robot does before its experiments."""

LEARN_CHUNK = 20
"""Episodes per idle-learning session: each session ends with a write-back (a checkpoint), so
a crash loses at most one session, and the dialog policy follows the learning as it goes."""


class SessionEnd(enum.Enum):
    """Why a learning session ended (`reasoning.learning.LearnReport.ended`)."""

    EPISODES = "episodes"
    """Its episode budget (one chunk of idle learning) is spent: the next session may follow."""
    STEPS = "steps"
    """Its step budget is spent."""
    CONVERGED = "converged"
    """Every task converged: there is nothing left to practise."""
    INTERRUPTED = "interrupted"
    """A request arrived (`IdleLearning.cut`) or the runtime stops (`IdleLearning.interrupt`);
    the session wrote what it had."""


@dataclass(frozen=True, slots=True)
class SessionEnded:
    """One learning session is over and its counts are in the knowledge base."""

    report: LearnReport
    """What the session did; `report.version` is the knowledge base's version after it."""
    end: SessionEnd
    """Why it ended."""
    episodes: int
    """Episodes of every session so far (the first practice included)."""
    steps: int
    """Steps of every session so far."""
    finished: bool
    """True when no further session will start: converged, or the episode budget is spent."""


class IdleLearning:
    """Runs a learner while the robot is idle, one session at a time (module docstring)."""

    def __init__(self, learner: Learner, budget: int = 0) -> None:
        """Prepare; nothing runs before `run` is a task and `start` is called.

        Args:
            learner: The idle learner; each `run` of it is one session.
            budget: Episodes at most over all sessions, `practise` included (0: no limit).
        """
        self.learner = learner
        self.budget = budget
        self.events: asyncio.Queue[SessionEnded] = asyncio.Queue()
        """Session ends, in order; the runtime's fold task takes them (or `interrupt` hands one
        back)."""
        self.reports: list[LearnReport] = []
        """Every session so far, the newest last."""
        self.on_start: Callable[[], None] | None = None
        """Called on the loop as each session starts (the runtime says so in ``--json`` runs)."""
        self._go = asyncio.Event()
        self._stop = threading.Event()
        self._running = False

    @property
    def running(self) -> bool:
        """True while a session is in its thread."""
        return self._running

    @property
    def finished(self) -> bool:
        """True when no session will start again: converged, or the budget is spent."""
        if self.reports and SessionEnd(self.reports[-1].ended) is SessionEnd.CONVERGED:
            return True
        return bool(self.budget) and self._episodes() >= self.budget

    def _episodes(self) -> int:
        return sum(len(r.episodes) for r in self.reports)

    def _ended(self, report: LearnReport) -> SessionEnded:
        self.reports.append(report)
        return SessionEnded(report, SessionEnd(report.ended), self._episodes(),
                            sum(r.steps for r in self.reports), self.finished)

    async def practise(self, learner: Learner) -> SessionEnded:
        """One blocking session of another learner (the first practice), counted with the rest.

        Runs before the idle-learning task is started; its end is returned, not put on
        `events`.
        """
        return self._ended(await asyncio.to_thread(learner.run, None))

    def start(self) -> None:
        """The robot is idle: start a session.

        A no-op when a session runs, an end is not yet taken, or learning is finished.
        """
        if self._running or self._go.is_set() or not self.events.empty() or self.finished:
            return
        self._stop.clear()
        self._go.set()

    def cut(self) -> None:
        """A request arrived: tell the running session to stop, and return at once.

        The learner cuts its episode short and writes back in its thread; the session's end
        then arrives on `events`. A session asked for by `start` but not yet begun never runs.
        """
        self._go.clear()
        if self._running:
            self._stop.set()

    async def interrupt(self) -> SessionEnded | None:
        """Stop the running session and wait for its end (shutdown: nothing may be lost).

        The learner writes back before the session ends. An end not yet taken is returned too;
        None when no session ran.
        """
        self._go.clear()
        if self._running:
            self._stop.set()
            return await self.events.get()
        if not self.events.empty():
            return self.events.get_nowait()
        return None

    async def run(self) -> None:
        """The task body: one session per `start`, until cancelled."""
        while True:
            await self._go.wait()
            if not self._go.is_set():  # interrupted between `start` and this wake-up
                continue
            self._running = True
            if self.on_start is not None:
                self.on_start()
            try:
                report = await asyncio.to_thread(self.learner.run, self._stop)
            finally:
                self._running = False
                self._go.clear()
            self.events.put_nowait(self._ended(report))

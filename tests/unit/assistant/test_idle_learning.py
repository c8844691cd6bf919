"""`IdleLearning`: sessions run one at a time, and the main loop hears of each end in order."""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Callable, Coroutine
from typing import Any

from assistant.runtime.learning import IdleLearning, SessionEnd, SessionEnded
from reasoning.learning import EpisodeLog, LearnReport, Task
from reasoning.protocols import Learner
from reasoning.store import LearnedKnowledge

TASK = Task("shop", "room1", ())
TIMEOUT = 10.0


class ScriptedLearner:
    """A learner whose sessions end as told: by their budget, converged, or on `stop`."""

    def __init__(self, ends: list[str], episodes: int = 3) -> None:
        self.ends = list(ends)
        self.episodes = episodes
        self.version = 0
        self.started = threading.Event()
        self.sessions = 0

    def run(self, stop: threading.Event | None = None,
            on_episode: Callable[[EpisodeLog], None] | None = None) -> LearnReport:
        self.sessions += 1
        end = self.ends.pop(0)
        self.started.set()
        if end == "interrupted":  # practise until told to stop
            assert stop is not None
            assert stop.wait(TIMEOUT)
        self.started.clear()
        self.version += 1
        logs = tuple(EpisodeLog(TASK, True, 10, 0) for _ in range(self.episodes))
        return LearnReport(logs, 10 * self.episodes, end, self.version, LearnedKnowledge("m"))


def _in_loop(body: Callable[[IdleLearning], Coroutine[Any, Any, None]],
             learning: IdleLearning) -> None:
    async def main() -> None:
        task = asyncio.create_task(learning.run(), name="idle-learning")
        try:
            await asyncio.wait_for(body(learning), TIMEOUT)
        finally:
            task.cancel()

    asyncio.run(main())


async def _next(learning: IdleLearning) -> SessionEnded:
    return await asyncio.wait_for(learning.events.get(), TIMEOUT)


def test_the_learner_is_a_learner() -> None:
    assert isinstance(ScriptedLearner([]), Learner)


def test_sessions_end_in_order_and_the_next_waits_for_start() -> None:
    learner = ScriptedLearner(["episodes", "episodes", "interrupted"])

    async def body(learning: IdleLearning) -> None:
        learning.start()
        first = await _next(learning)
        await asyncio.sleep(0)  # no second session without a start
        assert learner.sessions == 1
        learning.start()
        second = await _next(learning)
        learning.start()
        await asyncio.to_thread(learner.started.wait, TIMEOUT)
        third = await learning.interrupt()
        assert third is not None
        ends = [first, second, third]
        assert [e.end for e in ends] == [SessionEnd.EPISODES, SessionEnd.EPISODES,
                                         SessionEnd.INTERRUPTED]
        assert [e.episodes for e in ends] == [3, 6, 9]
        assert [e.report.version for e in ends] == [1, 2, 3]
        assert learning.events.empty()

    _in_loop(body, IdleLearning(learner))


def test_an_end_not_yet_taken_is_handed_to_interrupt() -> None:
    learner = ScriptedLearner(["episodes"])

    async def body(learning: IdleLearning) -> None:
        learning.start()
        while learning.events.empty():
            await asyncio.sleep(0.01)
        ended = await learning.interrupt()
        assert ended is not None and ended.end is SessionEnd.EPISODES
        assert await learning.interrupt() is None

    _in_loop(body, IdleLearning(learner))


def test_interrupt_before_the_session_began_runs_none() -> None:
    learner = ScriptedLearner(["episodes"])

    async def body(learning: IdleLearning) -> None:
        learning.start()
        assert await learning.interrupt() is None
        for _ in range(5):
            await asyncio.sleep(0)
        assert learner.sessions == 0 and learning.events.empty()

    _in_loop(body, IdleLearning(learner))


def test_nothing_starts_after_convergence() -> None:
    learner = ScriptedLearner(["converged", "episodes"])

    async def body(learning: IdleLearning) -> None:
        learning.start()
        ended = await _next(learning)
        assert ended.end is SessionEnd.CONVERGED and ended.finished
        learning.start()
        await asyncio.sleep(0.05)
        assert learner.sessions == 1 and learning.events.empty()

    _in_loop(body, IdleLearning(learner))


def test_the_budget_counts_the_first_practice() -> None:
    learner = ScriptedLearner(["episodes", "episodes"], episodes=3)
    first = ScriptedLearner(["episodes"], episodes=4)

    async def body(learning: IdleLearning) -> None:
        practised = await learning.practise(first)
        assert (practised.episodes, practised.finished) == (4, False)
        assert learning.events.empty()  # returned, not queued
        learning.start()
        ended = await _next(learning)
        assert (ended.episodes, ended.steps, ended.finished) == (7, 70, True)
        learning.start()
        await asyncio.sleep(0.05)
        assert learner.sessions == 1

    _in_loop(body, IdleLearning(learner, budget=6))


def test_cut_returns_at_once_and_the_end_arrives_on_events() -> None:
    learner = ScriptedLearner(["interrupted"])

    async def body(learning: IdleLearning) -> None:
        learning.start()
        await asyncio.to_thread(learner.started.wait, TIMEOUT)
        learning.cut()  # no await: the request does not wait for the write-back
        ended = await _next(learning)
        assert ended.end is SessionEnd.INTERRUPTED and ended.report.version == 1
        assert not learning.running

    _in_loop(body, IdleLearning(learner))


def test_each_session_start_is_reported() -> None:
    learner = ScriptedLearner(["episodes", "episodes"])
    learning = IdleLearning(learner)
    started: list[int] = []
    learning.on_start = lambda: started.append(learner.sessions)

    async def body(learning: IdleLearning) -> None:
        learning.start()
        await _next(learning)
        learning.start()
        await _next(learning)
        assert started == [0, 1]

    _in_loop(body, learning)

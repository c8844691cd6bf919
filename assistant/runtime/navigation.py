"""Navigation legs of a delivery, driven over the bus: `NavGoal` out, `NavResult` back.

The navigation stack (EKF, executor, navigator) serves ``nav/goal`` on the bus; this client is
what a delivery awaits. A leg's result is the `NavResult` itself, whatever drove it (expected
failures are data): the stack's answer, or one made here when no answer can come. The client
also watches the simulator's liveliness: when the simulator dies mid-leg the leg ends as
``interrupted`` at once (within the bus's liveliness delay, well under a second for a process
that exits), and `resume` waits for a simulator to come back so the delivery can drive the leg
again.
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import time
from collections.abc import Awaitable, Callable, Mapping
from typing import Any, Protocol

from bus.keys import Keys
from bus.messages import NavGoal, NavResult, NavStatus
from bus.protocols import Subscription, Transport

Progress = Callable[[float, str], Awaitable[None]]
"""Told a leg's progress as it drives: the fraction done, in [0, 1], and a line saying it."""


class Legs(Protocol):
    """What a delivery drives its legs with (our navigation, Nav2, or the grid simulator)."""

    async def navigate(self, task_id: str, goal: str, stamp: float = 0.0,
                       factors: Mapping[str, str] | None = None,
                       timeout_s: float = 600.0, progress: Progress | None = None
                       ) -> NavResult:
        """Drive to the region `goal` from wherever the robot is (`progress`: if it can tell)."""
        ...

    async def resume(self, timeout_s: float | None = None) -> bool:
        """Wait until legs can be driven again (after the simulator died); False on timeout."""
        ...


class SimWatch:
    """Tracks whether the simulator's liveliness token is alive."""

    def __init__(self) -> None:
        self.alive = asyncio.Event()
        self.dead = asyncio.Event()
        self.dead.set()

    async def wait_alive(self, timeout_s: float | None = None) -> bool:
        """Wait until it is alive (at once if it is); False on timeout."""
        try:
            await asyncio.wait_for(self.alive.wait(), timeout_s)
        except TimeoutError:
            return False
        return True

    def set(self, alive: bool) -> None:
        """Record an appear (True) or disappear (False) event."""
        if alive:
            self.dead.clear()
            self.alive.set()
        else:
            self.alive.clear()
            self.dead.set()


class BusNavigation:
    """Sends navigation goals and awaits their results by task id."""

    def __init__(self, bus: Transport, keys: Keys, sim: SimWatch,
                 clock: Callable[[], float] = time.monotonic, max_steps: int = 400,
                 robot: str = "simulator") -> None:
        self.bus = bus
        self.robot = robot
        """What drives the legs, as the failure messages name it."""
        self.clock = clock
        self.keys = keys
        self.sim = sim
        self.max_steps = max_steps
        self._results: Subscription | None = None
        self._waiting: dict[str, asyncio.Future[NavResult]] = {}
        self._ids = itertools.count(1)
        self._reader: asyncio.Task[None] | None = None

    async def start(self) -> None:
        """Subscribe to ``nav/result`` (call once, before the first leg)."""
        self._results = self.bus.subscribe(self.keys.nav_result, expected=NavResult)
        self._reader = asyncio.create_task(self._read(), name="nav-results")

    async def close(self) -> None:
        """Stop reading results; pending legs end as cancelled."""
        if self._reader is not None:
            self._reader.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._reader
        if self._results is not None:
            await self._results.close()

    async def _read(self) -> None:
        assert self._results is not None
        async for _key, msg in self._results:
            if isinstance(msg, NavResult):
                fut = self._waiting.pop(msg.task_id, None)
                if fut is not None and not fut.done():
                    fut.set_result(msg)

    async def navigate(self, task_id: str, goal: str, stamp: float = 0.0,
                       factors: Mapping[str, str] | None = None,
                       timeout_s: float = 600.0, progress: Progress | None = None
                       ) -> NavResult:
        """Drive to the region `goal`; returns when the stack reports or the robot goes away."""
        if not self.sim.alive.is_set():  # no goal sent: the result names the delivery
            return self._unanswered(task_id, NavStatus.INTERRUPTED,
                                    f"{self.robot} not running")
        leg_id = f"{task_id}/leg{next(self._ids)}"
        fut: asyncio.Future[NavResult] = asyncio.get_running_loop().create_future()
        self._waiting[leg_id] = fut
        await self.bus.publish(self.keys.nav_goal, NavGoal(
            stamp=stamp or self.clock(), task_id=leg_id, goal=goal, factors=dict(factors or {}),
            max_steps=self.max_steps))
        died = asyncio.create_task(self.sim.dead.wait(), name="sim-died")
        either: set[asyncio.Future[Any]] = {fut, died}
        try:
            done, _ = await asyncio.wait(either, timeout=timeout_s,
                                         return_when=asyncio.FIRST_COMPLETED)
        finally:
            died.cancel()
            self._waiting.pop(leg_id, None)
        if fut in done:
            return fut.result()
        fut.cancel()
        if died in done:
            return self._unanswered(leg_id, NavStatus.INTERRUPTED,
                                    f"the {self.robot} stopped during the leg")
        return self._unanswered(leg_id, NavStatus.FAILED, f"no result in {timeout_s:.0f} s")

    def _unanswered(self, task_id: str, status: NavStatus, message: str) -> NavResult:
        """The result of a leg the stack did not answer (nothing driven, as far as we know)."""
        return NavResult(stamp=self.clock(), task_id=task_id, success=False, steps=0, cost=0.0,
                         status=status, message=message)

    async def resume(self, timeout_s: float | None = None) -> bool:
        """Wait until a simulator is alive again; False on timeout."""
        return await self.sim.wait_alive(timeout_s)

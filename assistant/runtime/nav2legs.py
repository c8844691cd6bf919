"""Delivery legs handed to Nav2 (``run --nav nav2``): one ``navigate_to_pose`` goal per leg.

A leg's goal is the region's anchor cell centre as a PoseStamped in the ``map`` frame (the
map's origin at cell (0, 0)'s corner, as `bus.ros2.convert.occupancy_grid` publishes it),
stamped 0 so Nav2 takes the latest transform whichever clock it runs on. Feedback
(``distance_remaining``) is the leg's progress and ``current_pose`` our ``pose``. Whatever
keeps the goal from succeeding is a failed leg with a message naming it (rejected, aborted
with Nav2's error code and text, cancelled, no result in time: the goal is then cancelled),
so the delivery takes its failure path; the server going away mid-leg interrupts the leg, as
the simulator dying does.
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import math
from collections.abc import Callable, Mapping
from typing import Any

from assistant.runtime.navigation import Progress, SimWatch
from bus.keys import Keys
from bus.messages import NavResult, NavStatus, Pose
from bus.protocols import Transport
from bus.ros2.action import ActionClient, GoalHandle, GoalStatus
from bus.ros2.convert import pose_stamped, quaternion_yaw
from sim_world.map_model import OfficeMap

NAVIGATE_TO_POSE = "nav2_msgs/action/NavigateToPose"
PROGRESS_STEP = 0.05
"""The leg's progress is reported each time it grows by this fraction."""


class Nav2Legs:
    """Drives each leg as one Nav2 goal; `sim` is the server's presence (set by the runtime)."""

    def __init__(self, client: ActionClient, office: OfficeMap, bus: Transport, keys: Keys,
                 clock: Callable[[], float], answer_timeout_s: float = 5.0) -> None:
        self.client = client
        self.office = office
        self.bus = bus
        self.keys = keys
        self.clock = clock
        self.answer_timeout_s = answer_timeout_s
        self.sim = SimWatch()
        self._ids = itertools.count(1)

    async def start(self) -> None:
        """Speak to the server (it is there: the runtime waited for it)."""
        await self.client.wait_for_server(self.answer_timeout_s)

    async def close(self) -> None:
        """Stop following the server."""
        await self.client.close()

    async def resume(self, timeout_s: float | None = None) -> bool:
        """Wait until the server is back; False on timeout."""
        return await self.sim.wait_alive(timeout_s)

    def goal_of(self, region: str) -> dict[str, Any]:
        """The NavigateToPose goal of a region: its anchor cell's centre in ``map``."""
        x, y = self.office.cell_center(self.office.region(region).anchor)
        return {"pose": pose_stamped(x, y, 0.0, 0.0), "behavior_tree": ""}

    async def navigate(self, task_id: str, goal: str, stamp: float = 0.0,
                       factors: Mapping[str, str] | None = None, timeout_s: float = 600.0,
                       progress: Progress | None = None) -> NavResult:
        """One leg to the region `goal`, as one Nav2 goal (its result also on ``nav/result``)."""
        result = await self._leg(f"{task_id}/leg{next(self._ids)}", goal, timeout_s, progress)
        await self.bus.publish(self.keys.nav_result, result)
        return result

    async def _leg(self, leg_id: str, goal: str, timeout_s: float,
                   progress: Progress | None) -> NavResult:
        if not self.sim.alive.is_set():
            return self._result(leg_id, NavStatus.INTERRUPTED, "Nav2 is not running")
        if not await self.client.wait_for_server(self.answer_timeout_s):
            return self._result(leg_id, NavStatus.INTERRUPTED, "Nav2 is not running")
        try:
            handle = await self.client.send_goal(self.goal_of(goal), self.answer_timeout_s)
        except TimeoutError:
            return self._result(leg_id, NavStatus.FAILED, "Nav2 did not answer the goal")
        if not handle.accepted:
            return self._result(leg_id, NavStatus.FAILED, "Nav2 rejected the goal")
        distance: list[float] = []
        pump = asyncio.create_task(self._follow(handle, goal, distance, progress),
                                   name="nav2-feedback")
        ended = asyncio.create_task(handle.result(timeout_s), name="nav2-result")
        died = asyncio.create_task(self.sim.dead.wait(), name="nav2-gone")
        try:
            await asyncio.wait({ended, died}, return_when=asyncio.FIRST_COMPLETED)
        finally:
            tasks: tuple[asyncio.Task[Any], ...] = (pump, died, ended)
            for task in tasks:
                if not task.done():
                    task.cancel()
            for task in tasks:
                with contextlib.suppress(asyncio.CancelledError, TimeoutError):
                    await task
            self.client.forget(handle)
        cells = distance[0] / self.office.cell_size if distance else 0.0
        if ended.cancelled():
            return self._result(leg_id, NavStatus.INTERRUPTED, "Nav2 went away during the leg")
        if isinstance(ended.exception(), TimeoutError):
            with contextlib.suppress(TimeoutError):
                await handle.cancel(self.answer_timeout_s)
            return self._result(leg_id, NavStatus.FAILED,
                                f"Nav2 goal timed out: no result in {timeout_s:g} s (cancelled)",
                                cells)
        done = ended.result()
        if done.status is GoalStatus.SUCCEEDED:
            return self._result(leg_id, NavStatus.SUCCEEDED, "", cells,
                                self.office.region(goal).anchor)
        code, text = done.result.get("error_code", 0), str(done.result.get("error_msg", ""))
        why = f"Nav2 goal {done.status.name.lower()}"
        if code or text:
            why += f" (error {code}{': ' + text if text else ''})"
        return self._result(leg_id, NavStatus.FAILED, why, cells)

    async def _follow(self, handle: GoalHandle, goal: str, distance: list[float],
                      progress: Progress | None) -> None:
        """Feedback as it comes: the leg's progress, our ``pose``."""
        reported = 0.0
        while True:
            fb = await handle.feedback.get()
            left = float(fb.get("distance_remaining", 0.0))
            if not distance and left > 0:
                distance.append(left)
            pose = fb.get("current_pose", {}).get("pose", {})
            pos = pose.get("position", {})
            x, y = float(pos.get("x", 0.0)), float(pos.get("y", 0.0))
            if math.isfinite(x) and math.isfinite(y) and (x or y):
                await self.bus.publish(self.keys.pose, Pose(
                    stamp=self.clock(), x=x, y=y,
                    theta=quaternion_yaw(pose.get("orientation", {"w": 1.0})),
                    cell=self.office.cell_at(x, y)))
            share = 1.0 - left / distance[0] if distance else 0.0
            share = min(1.0, max(0.0, share))
            if progress is not None and share >= reported + PROGRESS_STEP:
                reported = share
                await progress(share, f"driving to {goal}: {left:.1f} m to go")

    def _result(self, leg_id: str, status: NavStatus, message: str, cost: float = 0.0,
                cell: tuple[int, int] | None = None) -> NavResult:
        return NavResult(stamp=self.clock(), task_id=leg_id,
                         success=status is NavStatus.SUCCEEDED, steps=0, cost=cost,
                         status=status, message=message, cell=cell)


"""A ROS 2 action client over `Ros2Node`, as rmw_zenoh carries an action.

An action ``<name>`` of type ``pkg/action/A`` is three services and two topics:
``<name>/_action/send_goal`` (``A_SendGoal``), ``<name>/_action/get_result`` (``A_GetResult``),
``<name>/_action/cancel_goal`` (``action_msgs/srv/CancelGoal``), and the topics
``<name>/_action/feedback`` (``A_FeedbackMessage``) and ``<name>/_action/status``
(``action_msgs/msg/GoalStatusArray``, transient local). A goal is named by 16 random bytes
(``unique_identifier_msgs/UUID``).

The client learns the server from its liveliness tokens: it is there while its ``send_goal``
service token is, and each service and topic is spoken with the type hash the server
announces, so a server built from another definition of the action still matches (our
computed hash where a token carries none). ``get_result`` is asked in short slices, each a
query answered when the goal ends, so no query outlives the caller's wait by more than a
slice and a process can always shut down.
"""

from __future__ import annotations

import asyncio
import contextlib
import enum
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from bus.protocols import LivelinessWatch
from bus.ros2.node import Ros2Node, Ros2ServiceClient, Ros2Subscription
from bus.ros2.wire import DEFAULT_QOS, LATCHED_QOS, LIVELINESS_ROOT, EntityKind, check_name
from bus.ros2.wire import parse_entity_token as _parse

CANCEL_GOAL = "action_msgs/srv/CancelGoal"
GOAL_STATUS_ARRAY = "action_msgs/msg/GoalStatusArray"
UUID_SIZE = 16


class GoalStatus(enum.IntEnum):
    """``action_msgs/msg/GoalStatus`` codes."""

    UNKNOWN = 0
    ACCEPTED = 1
    EXECUTING = 2
    CANCELING = 3
    SUCCEEDED = 4
    CANCELED = 5
    ABORTED = 6

    @property
    def terminal(self) -> bool:
        """True once the goal has ended (succeeded, cancelled or aborted)."""
        return self in (GoalStatus.SUCCEEDED, GoalStatus.CANCELED, GoalStatus.ABORTED)


def _status(code: int) -> GoalStatus:
    try:
        return GoalStatus(int(code))
    except ValueError:
        return GoalStatus.UNKNOWN


def uuid_msg(goal_id: bytes) -> dict[str, Any]:
    """A unique_identifier_msgs/UUID of 16 bytes."""
    return {"uuid": np.frombuffer(goal_id, dtype=np.uint8).copy()}


def uuid_bytes(msg: Mapping[str, Any]) -> bytes:
    """The 16 bytes of a decoded unique_identifier_msgs/UUID."""
    return bytes(np.asarray(msg["uuid"], dtype=np.uint8).tobytes())


@dataclass(frozen=True, slots=True)
class GoalResult:
    """How a goal ended: its terminal status and the action's result message."""

    status: GoalStatus
    result: dict[str, Any]


class GoalHandle:
    """One goal sent: its id, whether the server took it, its feedback and status as they come."""

    def __init__(self, client: ActionClient, goal_id: bytes, accepted: bool) -> None:
        self.client = client
        self.goal_id = goal_id
        self.accepted = accepted
        self.status = GoalStatus.ACCEPTED if accepted else GoalStatus.UNKNOWN
        """The latest status the server published for this goal."""
        self.feedback: asyncio.Queue[dict[str, Any]] = asyncio.Queue(maxsize=64)
        """The action's feedback messages (the oldest dropped when nobody reads)."""

    def _feedback(self, message: dict[str, Any]) -> None:
        if self.feedback.full():
            self.feedback.get_nowait()
        self.feedback.put_nowait(message)

    async def result(self, timeout: float, slice_s: float = 1.0) -> GoalResult:
        """Wait for the goal to end (TimeoutError after ``timeout`` seconds)."""
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"goal {self.goal_id.hex()[:8]} did not end in {timeout:g} s")
            try:
                resp = await self.client.get_result.call({"goal_id": uuid_msg(self.goal_id)},
                                                         timeout=min(left, slice_s))
            except TimeoutError:
                continue
            # Answered when the goal ends; a server that lost the goal says UNKNOWN at once.
            status = _status(resp.get("status", 0))
            if status.terminal:
                self.status = status
            return GoalResult(status, dict(resp.get("result", {})))

    async def cancel(self, timeout: float = 5.0) -> bool:
        """Ask the server to cancel the goal; True when it says it is cancelling it."""
        resp = await self.client.cancel_goal.call(
            {"goal_info": {"goal_id": uuid_msg(self.goal_id), "stamp": {}}}, timeout=timeout)
        return int(resp.get("return_code", -1)) == 0


class ActionClient:
    """Sends goals to one action server (see the module docstring)."""

    def __init__(self, node: Ros2Node, name: str, action_type: str) -> None:
        self.node = node
        self.name = check_name("action name", name)
        self.action_type = action_type
        base = self.name + "/_action/"
        self._send_name, self._result_name = base + "send_goal", base + "get_result"
        self._cancel_name = base + "cancel_goal"
        self._feedback_name, self._status_name = base + "feedback", base + "status"
        self._hashes: dict[str, str] = {}
        self._servers: set[str] = set()
        self.up = asyncio.Event()
        """Set while the server's send_goal service is announced."""
        self.down = asyncio.Event()
        """Set while it is not."""
        self.down.set()
        self._complete = asyncio.Event()
        self._watch: LivelinessWatch | None = None
        self._tasks: list[asyncio.Task[None]] = []
        self._handles: dict[bytes, GoalHandle] = {}
        self._send: Ros2ServiceClient | None = None
        self._get_result: Ros2ServiceClient | None = None
        self._cancel: Ros2ServiceClient | None = None
        self._subs: list[Ros2Subscription] = []

    @property
    def get_result(self) -> Ros2ServiceClient:
        """The get_result service client (after `wait_for_server`)."""
        if self._get_result is None:
            raise RuntimeError("ActionClient: wait_for_server first")
        return self._get_result

    @property
    def cancel_goal(self) -> Ros2ServiceClient:
        """The cancel_goal service client (after `wait_for_server`)."""
        if self._cancel is None:
            raise RuntimeError("ActionClient: wait_for_server first")
        return self._cancel

    async def start(self) -> ActionClient:
        """Watch the ROS graph for the server's tokens (returns at once)."""
        if self._watch is None:
            self._watch = self.node.bus.watch_liveliness(
                f"{LIVELINESS_ROOT}/{self.node.domain}/**", history=True)
            self._tasks.append(asyncio.create_task(self._read_tokens(),
                                                   name=f"action-graph{self.name}"))
        return self

    async def _read_tokens(self) -> None:
        assert self._watch is not None
        names = {self._send_name, self._result_name, self._cancel_name, self._feedback_name,
                 self._status_name}
        async for event in self._watch:
            tok = _parse(event.key)
            if tok is None or tok.topic not in names or tok.domain != self.node.domain:
                continue
            if tok.kind not in (EntityKind.SERVICE, EntityKind.PUBLISHER):
                continue
            if event.alive:
                self._hashes[tok.topic] = tok.type_hash
                if len(self._hashes) == len(names):
                    self._complete.set()
            if tok.topic == self._send_name and tok.kind is EntityKind.SERVICE:
                (self._servers.add if event.alive else self._servers.discard)(event.key)
                if self._servers:
                    self.down.clear()
                    self.up.set()
                else:
                    self.up.clear()
                    self.down.set()

    async def wait_for_server(self, timeout: float, settle_s: float = 0.5) -> bool:
        """Wait until the server is announced and speak to it; False on timeout.

        After its send_goal token, the other tokens are waited for up to ``settle_s`` seconds
        (they come together), so each entity is made with the hash its server announces.
        """
        await self.start()
        try:
            await asyncio.wait_for(self.up.wait(), timeout)
        except TimeoutError:
            return False
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(self._complete.wait(), settle_s)
        if self._send is None:
            await self._make_entities()
        return True

    async def _make_entities(self) -> None:
        t, n, h = self.action_type, self.node, self._hashes.get
        self._send = await n.client(self._send_name, f"{t}_SendGoal", h(self._send_name))
        self._get_result = await n.client(self._result_name, f"{t}_GetResult",
                                          h(self._result_name))
        self._cancel = await n.client(self._cancel_name, CANCEL_GOAL, h(self._cancel_name))
        feedback = await n.subscription(self._feedback_name, f"{t}_FeedbackMessage",
                                        DEFAULT_QOS, type_hash=h(self._feedback_name))
        status = await n.subscription(self._status_name, GOAL_STATUS_ARRAY, LATCHED_QOS,
                                      type_hash=h(self._status_name))
        self._subs = [feedback, status]
        self._tasks.append(asyncio.create_task(self._read_feedback(feedback),
                                               name=f"action-feedback{self.name}"))
        self._tasks.append(asyncio.create_task(self._read_status(status),
                                               name=f"action-status{self.name}"))

    async def _read_feedback(self, sub: Ros2Subscription) -> None:
        async for msg in sub:
            handle = self._handles.get(uuid_bytes(msg.message["goal_id"]))
            if handle is not None:
                handle._feedback(dict(msg.message["feedback"]))

    async def _read_status(self, sub: Ros2Subscription) -> None:
        async for msg in sub:
            for entry in msg.message.get("status_list", ()):
                handle = self._handles.get(uuid_bytes(entry["goal_info"]["goal_id"]))
                if handle is not None:
                    handle.status = _status(entry.get("status", 0))

    async def send_goal(self, goal: Mapping[str, Any], timeout: float = 5.0) -> GoalHandle:
        """Send one goal (after `wait_for_server`); the handle says whether it was accepted.

        Raises:
            TimeoutError: The server did not answer within ``timeout`` seconds.
        """
        if self._send is None:
            raise RuntimeError("ActionClient: wait_for_server first")
        goal_id = os.urandom(UUID_SIZE)
        handle = GoalHandle(self, goal_id, accepted=False)
        self._handles[goal_id] = handle  # before sending: feedback may come before the reply
        resp = await self._send.call({"goal_id": uuid_msg(goal_id), "goal": dict(goal)},
                                     timeout=timeout)
        handle.accepted = bool(resp.get("accepted", False))
        if handle.accepted:
            handle.status = max(handle.status, GoalStatus.ACCEPTED)
        else:
            self._handles.pop(goal_id, None)
        return handle

    def forget(self, handle: GoalHandle) -> None:
        """Stop routing feedback and status to a goal that has ended."""
        self._handles.pop(handle.goal_id, None)

    async def close(self) -> None:
        """Stop watching and reading (the node closes the entities)."""
        for task in self._tasks:
            task.cancel()
        for task in self._tasks:
            with contextlib.suppress(asyncio.CancelledError):
                await task
        self._tasks.clear()
        if self._watch is not None:
            await self._watch.close()
            self._watch = None


__all__ = ["ActionClient", "GoalHandle", "GoalResult", "GoalStatus", "uuid_bytes", "uuid_msg"]

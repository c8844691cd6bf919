"""Drives the real `krr-assistant run` in a child process on a private loopback bus.

The test process opens the bus hub on a free port first, so it sees every message from the
start; the runtime and its simulator child join it. Tests wait on what arrives, never sleep:
`RuntimeProcess.wait_line`/`wait_event` wake on each output line of the runtime,
`Captured.wait_for` on each captured bus message, and both fail with what they did see when
the thing waited for does not come.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import signal
import subprocess
import sys
from collections.abc import AsyncIterator, Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bus.config import ZenohConfig
from bus.keys import Keys
from bus.protocols import Transport
from bus.zenoh_transport import ZenohTransport
from speech.phrases import request_sentence
from tests.fixtures.net import free_port
from tests.fixtures.person import TypedPerson

Line = dict[str, Any]
"""One JSON line of the runtime's output."""


@dataclass
class Captured:
    """Every message seen on the watched keys, in arrival order."""

    messages: list[tuple[str, Any]] = field(default_factory=list)
    lines: list[dict[str, Any]] = field(default_factory=list)
    _arrived: asyncio.Condition = field(default_factory=asyncio.Condition, repr=False)

    def of(self, suffix: str) -> list[Any]:
        return [m for k, m in self.messages if k.endswith("/" + suffix)]

    async def add(self, key: str, msg: Any) -> None:
        async with self._arrived:
            self.messages.append((key, msg))
            self._arrived.notify_all()

    async def wait_for(self, suffix: str, done: Callable[[list[Any]], bool],
                       timeout: float) -> list[Any]:
        """The messages on `suffix` once `done` holds for them (captured already or to come).

        Raises:
            TimeoutError: `done` did not hold within `timeout` seconds (the message says what
                had arrived on `suffix`).
        """
        async def until() -> list[Any]:
            async with self._arrived:
                await self._arrived.wait_for(lambda: done(self.of(suffix)))
                return self.of(suffix)
        try:
            return await asyncio.wait_for(until(), timeout)
        except TimeoutError:
            got = self.of(suffix)
            raise TimeoutError(f"{suffix}: not there after {timeout} s; {len(got)} messages "
                               f"arrived, the last: {got[-5:]}") from None


class RuntimeProcess:
    """`krr-assistant run --json ...` as a child, with its stdout parsed as JSON lines."""

    def __init__(self, argv: Sequence[str], port: int, state_dir: Path,
                 env: dict[str, str] | None = None) -> None:
        self.port = port
        self.argv = [sys.executable, "-m", "assistant.cli", "run", "--json", "--tts", "none",
                     "--bus-port", str(port), "--state-dir", str(state_dir), *argv]
        self.env = {**os.environ, "PYTHONUNBUFFERED": "1", "PYTHONFAULTHANDLER": "1", **(env or {})}
        self.proc: asyncio.subprocess.Process | None = None
        self.lines: list[Line] = []
        """Every JSON line printed so far."""
        self.monitor_lines: list[dict[str, Any]] = []
        self.stderr = b""
        self._reader: asyncio.Task[None] | None = None
        self._new_line = asyncio.Condition()
        self._ended = False
        self._cursor = 0
        """Where `wait_event` goes on from: just past the line its last call returned."""

    async def start(self, stdin: bool = False) -> None:
        self.proc = await asyncio.create_subprocess_exec(
            *self.argv, stdin=subprocess.PIPE if stdin else subprocess.DEVNULL,
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=self.env)
        self._reader = asyncio.create_task(self._read())

    async def _read(self) -> None:
        assert self.proc is not None and self.proc.stdout is not None
        try:
            async for raw in self.proc.stdout:
                with contextlib.suppress(ValueError):
                    doc = json.loads(raw)
                    async with self._new_line:
                        self.lines.append(doc)
                        self._new_line.notify_all()
        finally:
            async with self._new_line:
                self._ended = True
                self._new_line.notify_all()

    async def follow(self, start: int = 0) -> AsyncIterator[tuple[int, Line]]:
        """(index, line) of every output line from index `start` on, as it is printed.

        Ends when the runtime's output ends.
        """
        i = start
        while True:
            async with self._new_line:
                await self._new_line.wait_for(lambda i=i: len(self.lines) > i or self._ended)
                batch = self.lines[i:]
            if not batch:
                return
            for doc in batch:
                yield i, doc
                i += 1

    async def _find(self, pred: Callable[[Line], bool], timeout: float, start: int
                    ) -> tuple[int, Line]:
        async def find() -> tuple[int, Line]:
            async for i, doc in self.follow(start):
                if pred(doc):
                    return i, doc
            raise EOFError(f"the runtime's output ended before a matching line; the last: "
                           f"{self.lines[-8:]}")
        try:
            return await asyncio.wait_for(find(), timeout)
        except TimeoutError:
            raise TimeoutError(f"no matching output line within {timeout} s; the last: "
                               f"{self.lines[-8:]}") from None

    async def wait_line(self, pred: Callable[[Line], bool], timeout: float,
                        start: int = 0) -> Line:
        """The first line from index `start` on (printed already or to come) that fits `pred`.

        Raises:
            TimeoutError: none within `timeout` seconds.
            EOFError: the runtime's output ended first.
        """
        return (await self._find(pred, timeout, start))[1]

    async def wait_event(self, pred: Callable[[Line], bool], timeout: float) -> Line:
        """The next line that fits `pred`, after the one the previous call returned.

        Raises:
            TimeoutError: none within `timeout` seconds.
            EOFError: the runtime's output ended first.
        """
        i, doc = await self._find(pred, timeout, self._cursor)
        self._cursor = i + 1
        return doc

    async def send(self, line: str) -> None:
        assert self.proc is not None and self.proc.stdin is not None
        self.proc.stdin.write((line + "\n").encode())
        await self.proc.stdin.drain()

    async def close_stdin(self) -> None:
        assert self.proc is not None and self.proc.stdin is not None
        self.proc.stdin.close()

    async def wait(self, timeout: float) -> int:
        assert self.proc is not None
        try:
            rc = await asyncio.wait_for(self.proc.wait(), timeout)
        finally:
            if self.proc.returncode is None:
                self.proc.kill()
                await self.proc.wait()
            if self._reader is not None:
                with contextlib.suppress(Exception):
                    await asyncio.wait_for(self._reader, 5)
            if self.proc.stderr is not None:
                self.stderr = await self.proc.stderr.read()
        return rc

    def interrupt(self) -> None:
        assert self.proc is not None
        self.proc.send_signal(signal.SIGINT)


async def open_hub(port: int) -> Transport:
    return await ZenohTransport.open(ZenohConfig.loopback(port))


WATCHED = ("belief", "dialog", "task", "knowledge", "pose", "nav/result", "request/error")


async def capture(bus: Transport, robot: str, into: Captured, stop: asyncio.Event,
                  suffixes: Sequence[str] = WATCHED) -> None:
    """Copy every message on `suffixes` into `into` until `stop` is set (then drain and end)."""
    keys = Keys(robot)
    subs = [bus.subscribe(keys.key(s), maxsize=100_000) for s in suffixes]

    async def drain(sub: Any) -> None:
        async for key, msg in sub:
            await into.add(key, msg)

    drains = [asyncio.create_task(drain(sub)) for sub in subs]
    try:
        await stop.wait()
    finally:
        for sub in subs:
            await sub.close()  # iteration ends after the messages already queued
        await asyncio.gather(*drains)


def is_question(doc: Line) -> bool:
    """A line where the robot asks something of the person (not the opening greeting)."""
    text = str(doc.get("text", ""))
    return doc.get("event") == "say" and text.endswith("?") and "help you" not in text


class TruthfulPerson:
    """Types truthful answers (`tests.fixtures.person.TypedPerson`) to the robot's questions."""

    def __init__(self, rt: RuntimeProcess, truth: tuple[str, str, str]) -> None:
        self.rt = rt
        self.person = TypedPerson(truth)

    def answer(self, question: str) -> str:
        return self.person.reply(question)

    async def run(self, start: int = 0) -> None:
        """Answer every question printed from output line `start` on, until cancelled."""
        async for _, doc in self.rt.follow(start):
            if is_question(doc):
                await self.rt.send(self.answer(str(doc["text"])))


def is_line(event: str, **fields: object) -> Callable[[Line], bool]:
    """A predicate: the output line is this event with these field values."""
    return lambda d: d.get("event") == event and all(d.get(k) == v for k, v in fields.items())


async def deliver_typed(rt: RuntimeProcess, truth: tuple[str, str, str],
                        task_id: str) -> tuple[int, Line]:
    """Type the request, answer truthfully; (index of the request's first line, the outcome)."""
    seen = len(rt.lines)
    person = asyncio.create_task(TruthfulPerson(rt, truth).run(start=seen))
    try:
        await rt.send(request_sentence(*truth))
        outcome = await rt.wait_line(is_line("outcome", task_id=task_id), 120, start=seen)
    finally:
        person.cancel()
    return seen, outcome


def learned_state(tmp: Path, br: float, episodes: int = 400, seed: int = 1,
                  map_path: Path | None = None) -> Path:
    """A state folder with knowledge learned by `krr-assistant learn` under blocking rate br."""
    state = tmp / f"learned-br{br}"
    extra = ["--map", str(map_path)] if map_path is not None else []
    subprocess.run([sys.executable, "-m", "assistant.cli", "learn", "--br", str(br),
                    "--episodes", str(episodes), "--seed", str(seed), "--state-dir", str(state),
                    *extra], check=True, capture_output=True, timeout=300)
    return state


@contextlib.asynccontextmanager
async def watched_bus(robot: str = "robot1") -> AsyncIterator[tuple[int, Captured, Transport]]:
    """A private bus whose hub is this test process, capturing `WATCHED` keys meanwhile."""
    port = free_port()
    got = Captured()
    stop = asyncio.Event()
    async with await open_hub(port) as hub:
        watcher = asyncio.create_task(capture(hub, robot, got, stop))
        try:
            yield port, got, hub
        finally:
            stop.set()
            await asyncio.wait_for(watcher, 10)

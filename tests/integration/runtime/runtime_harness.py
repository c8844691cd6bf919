"""Drives the real `krr-assistant run` in a child process on a private loopback bus.

The test process opens the bus hub on a free port first, so it sees every message from the
start; the runtime and its simulator child join it.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import signal
import subprocess
import sys
from collections.abc import AsyncIterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from assistant.dialog.actions import truthful_typed_answer
from bus.config import ZenohConfig
from bus.keys import Keys
from bus.protocols import Transport
from bus.zenoh_transport import ZenohTransport
from speech.phrases import PhraseIndex
from tests.fixtures.audio import VOCAB
from tests.fixtures.net import free_port


@dataclass
class Captured:
    messages: list[tuple[str, Any]] = field(default_factory=list)
    lines: list[dict[str, Any]] = field(default_factory=list)

    def of(self, suffix: str) -> list[Any]:
        return [m for k, m in self.messages if k.endswith("/" + suffix)]


class RuntimeProcess:
    """`krr-assistant run --json ...` as a child, with its stdout parsed as JSON lines."""

    def __init__(self, argv: Sequence[str], port: int, state_dir: Path,
                 env: dict[str, str] | None = None) -> None:
        self.port = port
        self.argv = [sys.executable, "-m", "assistant.cli", "run", "--json", "--tts", "none",
                     "--bus-port", str(port), "--state-dir", str(state_dir), *argv]
        self.env = {**os.environ, "PYTHONUNBUFFERED": "1", "PYTHONFAULTHANDLER": "1", **(env or {})}
        self.proc: asyncio.subprocess.Process | None = None
        self.lines: list[dict[str, Any]] = []
        self.monitor_lines: list[dict[str, Any]] = []
        self.stderr = b""
        self._reader: asyncio.Task[None] | None = None
        self.events: asyncio.Queue[dict[str, Any]] = asyncio.Queue()

    async def start(self, stdin: bool = False) -> None:
        self.proc = await asyncio.create_subprocess_exec(
            *self.argv, stdin=subprocess.PIPE if stdin else subprocess.DEVNULL,
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=self.env)
        self._reader = asyncio.create_task(self._read())

    async def _read(self) -> None:
        assert self.proc is not None and self.proc.stdout is not None
        async for raw in self.proc.stdout:
            with contextlib.suppress(ValueError):
                doc = json.loads(raw)
                self.lines.append(doc)
                await self.events.put(doc)

    async def wait_event(self, pred: Any, timeout: float) -> dict[str, Any]:
        async def find() -> dict[str, Any]:
            while True:
                doc = await self.events.get()
                if pred(doc):
                    return doc
        return await asyncio.wait_for(find(), timeout)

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
    keys = Keys(robot)

    async def one(suffix: str) -> None:
        sub = bus.subscribe(keys.key(suffix), maxsize=100_000)
        try:
            while not stop.is_set():
                try:
                    key, msg = await sub.recv(timeout=0.2)
                except TimeoutError:
                    continue
                except EOFError:
                    return
                into.messages.append((key, msg))
        finally:
            await sub.close()

    await asyncio.gather(*(one(s) for s in suffixes))


class TruthfulPerson:
    """Answers the robot's questions (read off its JSON lines) truthfully, by typing."""

    def __init__(self, rt: RuntimeProcess, truth: tuple[str, str, str]) -> None:
        self.rt = rt
        self.truth = dict(zip(("item", "room", "person"), truth, strict=True))
        self.index = PhraseIndex.build(VOCAB)

    def answer(self, question: str) -> str:
        return truthful_typed_answer(question, self.truth, self.index)

    async def run(self, start: int = 0) -> None:
        seen = start
        while True:
            await asyncio.sleep(0.02)
            for doc in self.rt.lines[seen:]:
                text = str(doc.get("text", ""))
                if doc.get("event") == "say" and text.endswith("?") and "help you" not in text:
                    await self.rt.send(self.answer(text))
            seen = len(self.rt.lines)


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

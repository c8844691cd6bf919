"""The runtime's console: lines in from stdin without blocking the loop, prose or JSON out."""

from __future__ import annotations

import asyncio
import json
import sys
import threading
import time
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass
from typing import Any, TextIO


@dataclass(frozen=True, slots=True)
class ConsoleLine:
    """One line a person typed (without the newline)."""

    text: str


class LineSource:
    """Lines from a text stream, read on one daemon thread and handed to the loop.

    Reading stdin blocks, so a thread does it and only `loop.call_soon_threadsafe` crosses into
    the event loop; the bounded queue makes a fast producer (a piped script) wait for the robot.
    End of input is reported as `None` after every line, and again on every later call (a
    dialog that meets the end of a script consumes one `None`; the main loop must still see the
    end and exit rather than wait for a line that never comes).
    """

    def __init__(self, stream: TextIO, maxsize: int = 64) -> None:
        self._stream = stream
        self._queue: asyncio.Queue[str | None] = asyncio.Queue(maxsize)
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._room = threading.Semaphore(maxsize)
        self._ended = False

    def start(self) -> None:
        """Start the reader thread (call from inside the running loop)."""
        self._loop = asyncio.get_running_loop()
        self._thread = threading.Thread(target=self._read, name="console-reader", daemon=True)
        self._thread.start()

    def _read(self) -> None:
        loop = self._loop
        if loop is None:  # pragma: no cover - start() sets it
            return
        try:
            for raw in self._stream:
                self._room.acquire()
                try:
                    loop.call_soon_threadsafe(self._queue.put_nowait, raw.rstrip("\r\n"))
                except RuntimeError:  # the loop closed: nobody is listening any more
                    return
        except (OSError, ValueError):  # stream closed under us at shutdown
            pass
        try:
            loop.call_soon_threadsafe(self._queue.put_nowait, None)
        except RuntimeError:
            return

    async def get(self, timeout: float | None = None) -> str | None:
        """The next line, or None at end of input (TimeoutError after `timeout` seconds)."""
        if self._ended:
            return None
        line = await asyncio.wait_for(self._queue.get(), timeout)
        if line is None:
            self._ended = True
        else:
            self._room.release()
        return line

    def __aiter__(self) -> AsyncIterator[str]:
        return self._lines()

    async def _lines(self) -> AsyncIterator[str]:
        while True:
            line = await self.get()
            if line is None:
                return
            yield line


class Console:
    """Prints what the runtime has to say: prose for a person, or one JSON object per line."""

    def __init__(self, json_lines: bool, out: TextIO | None = None, err: TextIO | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.json_lines = json_lines
        self._clock = clock
        """Stamps JSON lines (``"t"``, seconds) so latencies can be read off a run's output."""
        self._out = out if out is not None else sys.stdout
        self._err = err if err is not None else sys.stderr

    def robot(self, text: str) -> None:
        """A sentence the robot says (also spoken when a synthesiser is on)."""
        self._emit({"event": "say", "text": text}, f"robot> {text}")

    def info(self, text: str, **fields: Any) -> None:
        """A status line (start-up choices, task progress)."""
        self._emit({"event": "info", "text": text, **fields}, f"  [{text}]")

    def event(self, name: str, prose: str, **fields: Any) -> None:
        """A structured event with its prose rendering."""
        self._emit({"event": name, **fields}, prose)

    def warn(self, text: str) -> None:
        """A one-line problem the runtime carries on after (no audio device, bad request)."""
        if self.json_lines:
            self._emit({"event": "warning", "text": text}, "")
        print(f"krr-assistant run: {text}", file=self._err, flush=True)

    def _emit(self, doc: dict[str, Any], prose: str) -> None:
        if self.json_lines:
            doc = {**doc, "t": round(self._clock(), 6)}
            print(json.dumps(doc, default=str), file=self._out, flush=True)
        elif prose:
            print(prose, file=self._out, flush=True)

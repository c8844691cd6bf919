"""The runtime's console: lines in from stdin without blocking the loop, prose or JSON out.

On a terminal (prose to a TTY) idle learning's progress is one status line updated in place
(`Console.progress`), not a line per learning session: the status line sits directly above the
cursor, so the line a person is typing on stays where it is, and an update rewrites the status
line and puts the cursor back (save cursor, up one line, erase it, write, restore cursor). Any
other output, and any line the person enters, leaves the status line as it stands, one line of
the transcript, and the next update starts a new one below. To a pipe or with ``--json`` a
progress line is written as `Console.info` writes it, byte for byte.
"""

from __future__ import annotations

import asyncio
import json
import os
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

    def __init__(self, stream: TextIO, maxsize: int = 64,
                 on_line: Callable[[], None] | None = None) -> None:
        self._stream = stream
        self._on_line = on_line
        """Called on the reader thread the moment each line is read (`Console.line_entered`:
        the terminal moved the cursor down a line)."""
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
                if self._on_line is not None:
                    self._on_line()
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


STATUS_UPDATE = "\x1b7\x1b[1A\r\x1b[2K{line}\x1b8"
"""Rewrite the line above the cursor in place: save the cursor (DECSC), up one line, erase it,
write, restore the cursor (DECRC), so whatever is being typed below it is left alone."""
DEFAULT_WIDTH = 80
"""Columns assumed when the terminal does not say."""


class Console:
    """Prints what the runtime has to say: prose for a person, or one JSON object per line."""

    def __init__(self, json_lines: bool, out: TextIO | None = None, err: TextIO | None = None,
                 clock: Callable[[], float] = time.monotonic, live: bool | None = None) -> None:
        """Print to `out` (stdout) and `err` (stderr).

        Args:
            json_lines: One JSON object per line instead of prose.
            out: Where output goes (default stdout).
            err: Where warnings go (default stderr).
            clock: Stamps JSON lines.
            live: Show `progress` as one status line updated in place (default: when the
                output is prose to a terminal); never with `json_lines`.
        """
        self.json_lines = json_lines
        self._clock = clock
        """Stamps JSON lines (``"t"``, seconds) so latencies can be read off a run's output."""
        self._out = out if out is not None else sys.stdout
        self._err = err if err is not None else sys.stderr
        self.live = not json_lines and (_isatty(self._out) if live is None else live)
        """Progress is a status line updated in place (module docstring)."""
        self._status = False
        """A status line is on screen, directly above the cursor."""
        self._lock = threading.Lock()
        """Output comes from the loop; `line_entered` from the stdin reader's thread."""

    def robot(self, text: str) -> None:
        """A sentence the robot says (also spoken when a synthesiser is on)."""
        self._emit({"event": "say", "text": text}, f"robot> {text}")

    def info(self, text: str, **fields: Any) -> None:
        """A status line (start-up choices, task progress)."""
        self._emit({"event": "info", "text": text, **fields}, f"  [{text}]")

    def progress(self, text: str, **fields: Any) -> None:
        """An `info` line that a terminal shows as one status line updated in place."""
        if not self.live:
            self.info(text, **fields)
            return
        line = _fit(f"  [{text}]", _width(self._out))
        with self._lock:
            if self._status:
                self._out.write(STATUS_UPDATE.format(line=line))
            else:
                self._out.write(line + "\n")
                self._status = True
            self._out.flush()

    def line_entered(self) -> None:
        """A line was entered at the terminal: the status line is no longer above the cursor."""
        with self._lock:
            self._status = False

    def event(self, name: str, prose: str, **fields: Any) -> None:
        """A structured event with its prose rendering."""
        self._emit({"event": name, **fields}, prose)

    def warn(self, text: str) -> None:
        """A one-line problem the runtime carries on after (no audio device, bad request)."""
        if self.json_lines:
            self._emit({"event": "warning", "text": text}, "")
        with self._lock:
            self._status = False
            print(f"krr-assistant run: {text}", file=self._err, flush=True)

    def _emit(self, doc: dict[str, Any], prose: str) -> None:
        if self.json_lines:
            doc = {**doc, "t": round(self._clock(), 6)}
            print(json.dumps(doc, default=str), file=self._out, flush=True)
        elif prose:
            with self._lock:
                self._status = False
                print(prose, file=self._out, flush=True)


def _isatty(stream: TextIO) -> bool:
    isatty = getattr(stream, "isatty", None)
    try:
        return bool(isatty()) if callable(isatty) else False
    except ValueError:  # closed
        return False


def _width(stream: TextIO) -> int:
    try:
        return os.get_terminal_size(stream.fileno()).columns or DEFAULT_WIDTH
    except (AttributeError, OSError, ValueError):  # not a real terminal (io.UnsupportedOperation)
        return DEFAULT_WIDTH


def _fit(line: str, width: int) -> str:
    """`line` cut to one row of the terminal (a wrapped status line could not be rewritten)."""
    if len(line) < width:
        return line
    return line[:max(0, width - 4)] + "..."

"""Synthesis around any back end: the prompt cache, playback, `--tts none`, and an async wrapper.

`AsyncSynthesizer` runs a blocking `Synthesizer` on its own single worker thread, so the event
loop never blocks and calls from several tasks are serialised; `cancel()` (barge-in: the person
started talking) stops the playback in progress.
"""

from __future__ import annotations

import asyncio
import shutil
import subprocess
import threading
import wave
from collections import OrderedDict
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Protocol

from bus.errors import BackendUnavailableError
from speech.protocols import Synthesizer


class PromptCache:
    """WAV bytes of prompts already synthesised, keyed by (text, voice, rate); least recent out."""

    def __init__(self, capacity: int = 256) -> None:
        """Keep at most `capacity` prompts."""
        self.capacity = capacity
        self._items: OrderedDict[tuple[str, str, int], bytes] = OrderedDict()
        self._lock = threading.Lock()
        self.hits = 0
        self.misses = 0

    def get(self, key: tuple[str, str, int]) -> bytes | None:
        """The cached WAV bytes, or None."""
        with self._lock:
            data = self._items.get(key)
            if data is None:
                self.misses += 1
                return None
            self._items.move_to_end(key)
            self.hits += 1
            return data

    def put(self, key: tuple[str, str, int], data: bytes) -> None:
        """Remember a prompt's WAV bytes."""
        with self._lock:
            self._items[key] = data
            self._items.move_to_end(key)
            while len(self._items) > self.capacity:
                self._items.popitem(last=False)


def write_silent_wav(path: str | Path, rate: int = 16000) -> None:
    """A valid WAV file with no samples."""
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes(b"")


def default_player() -> tuple[str, ...] | None:
    """A command that plays a WAV file given as its last argument (aplay, paplay or sox's play)."""
    for exe, args in (("aplay", ("-q",)), ("paplay", ()), ("play", ("-q",))):
        found = shutil.which(exe)
        if found:
            return (found, *args)
    return None


class WavPlayer(Protocol):
    """Plays one WAV file at a time: `Player` (a command) or a PortAudio device's player."""

    epoch: int
    """How many times `cancel()` was called."""

    def play(self, path: str | Path, since: int | None = None) -> bool:
        """Play the file to the end; False when cancelled.

        `since`: the `epoch` when the caller decided to play; a `cancel()` after it stops this
        playback too, even one that has not begun (None: only later cancels count).
        """
        ...

    def cancel(self) -> None:
        """Stop the file being played now, and those asked for before (any thread)."""
        ...


class Player:
    """Plays WAV files one at a time with an external command; `cancel()` stops the current one."""

    def __init__(self, command: Sequence[str] | None = None) -> None:
        """Use `command` (+ the file) to play; None: autodetect (see `default_player`)."""
        self.command = tuple(command) if command is not None else default_player()
        self._current: subprocess.Popen[bytes] | None = None
        self._lock = threading.Lock()
        self._cancelled = threading.Event()
        self.epoch = 0
        self.started = threading.Event()
        """Set while a file is playing (tests and barge-in logic can wait on it)."""

    def play(self, path: str | Path, since: int | None = None) -> bool:
        """Play a file to the end; False when cancelled (see `WavPlayer.play` for `since`).

        Raises:
            BackendUnavailableError: No player command is available.
        """
        if self.command is None:
            raise BackendUnavailableError(
                "no audio player found (aplay, paplay or sox's play); use --tts none"
            )
        self._cancelled.clear()
        if since is not None and since != self.epoch:
            return False
        with self._lock:
            proc = subprocess.Popen([*self.command, str(path)], stdout=subprocess.DEVNULL,
                                    stderr=subprocess.DEVNULL)
            self._current = proc
            self.started.set()
        try:
            proc.wait()
        finally:
            with self._lock:
                self._current = None
                self.started.clear()
        return not self._cancelled.is_set()

    def cancel(self) -> None:
        """Stop the file being played, if any."""
        with self._lock:
            self.epoch += 1
            self._cancelled.set()
            if self._current is not None and self._current.poll() is None:
                self._current.terminate()


class SilentSynthesizer:
    """`--tts none`: speaks nothing; `to_file` writes a valid, empty WAV."""

    name = "none"

    def speak(self, text: str) -> None:
        """Do nothing (the words still appear as text)."""

    def to_file(self, text: str, path: str) -> None:
        """Write a WAV with no samples."""
        write_silent_wav(path)

    def cancel(self) -> None:
        """Nothing to stop."""


class AsyncSynthesizer:
    """Runs a blocking synthesiser on one worker thread; awaitable and cancellable."""

    def __init__(self, synthesizer: Synthesizer) -> None:
        """Wrap a synthesiser (its calls then all happen on one thread, one at a time)."""
        self.synthesizer = synthesizer
        self.name = synthesizer.name
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix=f"tts-{self.name}")

    async def speak(self, text: str) -> None:
        """Speak without blocking the loop; cancelling the task stops the playback."""
        loop = asyncio.get_running_loop()
        future = loop.run_in_executor(self._pool, self.synthesizer.speak, text)
        try:
            await asyncio.shield(future)
        except asyncio.CancelledError:
            self.cancel()
            raise

    async def to_file(self, text: str, path: str) -> None:
        """Write the spoken text to a WAV file without blocking the loop."""
        loop = asyncio.get_running_loop()
        await loop.run_in_executor(self._pool, self.synthesizer.to_file, text, path)

    def cancel(self) -> None:
        """Barge-in: stop what is being spoken now (safe from any thread)."""
        cancel = getattr(self.synthesizer, "cancel", None)
        if callable(cancel):
            cancel()

    def close(self) -> None:
        """Stop the worker thread (after the current call)."""
        self.cancel()
        self._pool.shutdown(wait=True, cancel_futures=True)

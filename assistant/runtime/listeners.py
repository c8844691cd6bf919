"""Where a person's answers come from at run time: typed lines, recordings (headless), a mic."""

from __future__ import annotations

import asyncio
import contextlib
import threading
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np
import numpy.typing as npt

from assistant.runtime.console import Console, LineSource
from bus.errors import DeviceLostError
from speech import live
from speech.echo_gate import EchoGate
from speech.frontend import AudioFrontend
from speech.protocols import SLOTS, Expectation, PromptKind, Recognition, Recognizer
from speech.recordings import RecordingSet


class TextListener:
    """Answers typed on the console (or read from a script), recognised as text."""

    def __init__(self, lines: LineSource, recognizer: Recognizer, console: Console,
                 echo: bool = False) -> None:
        self.lines = lines
        self.recognizer = recognizer
        self.console = console
        self.echo = echo

    async def listen(self, expect: Expectation) -> Recognition | None:
        """The next line under `expect` (None at end of input)."""
        line = await self.lines.get()
        if line is None:
            return None
        if self.echo:
            self.console.event("typed", f"you> {line}", text=line)
        return self.recognizer.recognize(line, expect)

    async def confirm(self, served: tuple[str, str, str]) -> Recognition | None:
        """"Is that right?" answered on the console."""
        return await self.listen(Expectation(PromptKind.CONFIRM, slot="item", value=served[0]))


class RecordingListener:
    """A simulated person answering with recordings (``--audio DIR``) to a real recogniser.

    The true request is known, so each answer is the WAV file that truthfully answers it.
    """

    def __init__(self, recordings: RecordingSet, frontend: AudioFrontend, console: Console,
                 rng: np.random.Generator) -> None:
        self.recordings = recordings
        self.frontend = frontend
        self.console = console
        self.rng = rng
        self.truth: tuple[str, str, str] | None = None

    def _truth_map(self) -> dict[str, str]:
        if self.truth is None:
            raise RuntimeError("RecordingListener.listen before a truth was set")
        return dict(zip(SLOTS, self.truth, strict=True))

    async def _hear(self, path: Path, expect: Expectation) -> Recognition:
        self.console.event("played", f"person> [{path.name}]", file=str(path))
        return await asyncio.to_thread(self.frontend.recognize_file, path, expect)

    async def opening(self) -> Recognition:
        """The person's request sentence for the current truth."""
        expect = Expectation(PromptKind.REQUEST)
        return await self._hear(self.recordings.answer(expect, self._truth_map(), self.rng),
                                expect)

    async def listen(self, expect: Expectation) -> Recognition | None:
        """The recording that truthfully answers `expect`."""
        return await self._hear(self.recordings.answer(expect, self._truth_map(), self.rng),
                                expect)

    async def confirm(self, served: tuple[str, str, str]) -> Recognition | None:
        """"Is that right?": yes exactly when the served request is the true one."""
        expect = Expectation(PromptKind.CONFIRM, slot="item", value=served[0])
        return await self._hear(self.recordings.yes_no(served == self.truth, self.rng), expect)


class LiveListener:
    """Answers spoken into a microphone (any iterable of 16 kHz int16 blocks), live.

    Listening starts while the robot may still be speaking: the first speech cuts the robot
    off (barge-in, `on_speech_start`), and the VAD ends the utterance after a short silence.

    One listening thread at a time reads the microphone. A caller that stops waiting (the main
    loop woken by the end of a learning session) does not stop the listening: the next call
    with the same expectation picks up the same listen and its result, so nothing said in
    between is lost or split between two readers. When the microphone goes away
    (`DeviceLostError`) the listener says so once and reads `fallback`, typed lines, from then on.
    With a `gate` the robot's own voice coming back into the microphone is never a turn (each
    utterance dropped as the robot's own words is said in an ``echo`` event).
    """

    def __init__(self, blocks: Iterable[npt.NDArray[np.int16]], recognizer: Recognizer,
                 console: Console, on_speech_start: Callable[[], None] | None = None,
                 wait_s: float = 8.0, fallback: TextListener | None = None,
                 gate: EchoGate | None = None) -> None:
        self.blocks = blocks
        self.gate = gate
        self.recognizer = recognizer
        self.console = console
        self.on_speech_start = on_speech_start
        self.wait_s = wait_s
        self.fallback = fallback
        """Typed input once the microphone is gone (None: the input ends then); its line
        source is started then."""
        self.lost = False
        """True once the microphone went away."""
        self._pending: asyncio.Future[Recognition] | None = None
        self._pending_expect: Expectation | None = None
        self._stop = threading.Event()
        self._dropped = 0

    def _listen_now(self, expect: Expectation, stop: threading.Event) -> Recognition:
        # Audio from before this question was asked (the robot getting ready, a drive) is
        # nobody's answer to it.
        drain = getattr(self.blocks, "drain", None)
        if callable(drain):
            drain()
        return live.listen(self.blocks, self.recognizer, expect, None, self.on_speech_start,
                           self.wait_s, stop, self.gate)

    async def _abandon(self) -> None:
        """Stop a listen nobody waits for any more (a different question is asked now)."""
        pending, self._pending = self._pending, None
        if pending is not None:
            self._stop.set()
            with contextlib.suppress(Exception):
                await pending

    async def listen(self, expect: Expectation) -> Recognition | None:
        """One utterance under `expect` (UNKNOWN when nobody spoke within `wait_s`)."""
        if self.lost:
            return await self._typed(expect)
        if self._pending is None or self._pending_expect != expect:
            await self._abandon()
            self._stop = threading.Event()
            self._pending = asyncio.ensure_future(
                asyncio.to_thread(self._listen_now, expect, self._stop))
            self._pending_expect = expect
        try:
            rec = await asyncio.shield(self._pending)
        except DeviceLostError as exc:
            self._pending = None
            self.lost = True
            if self.fallback is not None:
                self.fallback.lines.start()  # stdin is read from now on
            self.console.warn(f"{exc}; carrying on with typed input"
                              if self.fallback is not None else f"{exc}; input ended")
            return await self._typed(expect)
        self._pending = None
        if self.gate is not None:
            for text in self.gate.dropped[self._dropped:]:
                self.console.event("echo", "", text=text)
            self._dropped = len(self.gate.dropped)
        self.console.event("spoken", f"you> ({rec.text or '...'})", text=rec.text,
                           latency_s=rec.latency_s)
        return rec

    async def _typed(self, expect: Expectation) -> Recognition | None:
        if self.fallback is None:
            return None
        return await self.fallback.listen(expect)

    async def opening(self) -> Recognition | None:
        """Wait for a request sentence (as long as it takes; None when the input ended)."""
        while True:
            rec = await self.listen(Expectation(PromptKind.REQUEST))
            if rec is None or self.lost or rec.text or rec.error:
                return rec

    async def confirm(self, served: tuple[str, str, str]) -> Recognition | None:
        """"Is that right?" answered aloud."""
        return await self.listen(Expectation(PromptKind.CONFIRM, slot="item", value=served[0]))

    async def close(self) -> None:
        """Stop listening (at shutdown)."""
        await self._abandon()

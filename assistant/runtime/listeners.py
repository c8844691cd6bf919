"""Where a person's answers come from at run time: typed lines, or recordings (headless)."""

from __future__ import annotations

import asyncio
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np
import numpy.typing as npt

from assistant.runtime.console import Console, LineSource
from speech import live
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
    """

    def __init__(self, blocks: Iterable[npt.NDArray[np.int16]], recognizer: Recognizer,
                 console: Console, on_speech_start: Callable[[], None] | None = None,
                 wait_s: float = 8.0) -> None:
        self.blocks = blocks
        self.recognizer = recognizer
        self.console = console
        self.on_speech_start = on_speech_start
        self.wait_s = wait_s

    async def listen(self, expect: Expectation) -> Recognition | None:
        """One utterance under `expect` (UNKNOWN when nobody spoke within `wait_s`)."""
        rec = await asyncio.to_thread(live.listen, self.blocks, self.recognizer, expect,
                                      None, self.on_speech_start, self.wait_s)
        self.console.event("spoken", f"you> ({rec.text or '...'})", text=rec.text,
                           latency_s=rec.latency_s)
        return rec

    async def opening(self) -> Recognition:
        """Wait for a request sentence (as long as it takes)."""
        while True:
            rec = await self.listen(Expectation(PromptKind.REQUEST))
            if rec is not None and (rec.text or rec.error):
                return rec

    async def confirm(self, served: tuple[str, str, str]) -> Recognition | None:
        """"Is that right?" answered aloud."""
        return await self.listen(Expectation(PromptKind.CONFIRM, slot="item", value=served[0]))

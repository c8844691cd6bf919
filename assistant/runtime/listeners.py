"""Where a person's answers come from at run time: typed lines, or recordings (headless)."""

from __future__ import annotations

import asyncio
from pathlib import Path

import numpy as np

from assistant.runtime.console import Console, LineSource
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

"""Where a person's answers come from at run time: typed lines (stdin or a script)."""

from __future__ import annotations

from assistant.runtime.console import Console, LineSource
from speech.protocols import Expectation, Recognition, Recognizer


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

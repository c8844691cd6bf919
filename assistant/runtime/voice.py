"""The robot's voice at run time: speak aloud, write WAVs in headless runs, or text only.

Whatever is missing (espeak-ng, pyttsx3, an audio player) is said once in one line, and the
robot carries on in text: its words always appear on the console too.
"""

from __future__ import annotations

import asyncio
import re
from pathlib import Path

from assistant.runtime.console import Console
from assistant.runtime.settings import Tts
from bus.errors import BackendUnavailableError
from speech.backends import make_synthesizer
from speech.synthesis import AsyncSynthesizer, default_player


class Voice:
    """Speaks (or records) each robot sentence without blocking the event loop."""

    def __init__(self, synth: AsyncSynthesizer | None, out_dir: Path | None, aloud: bool,
                 description: str) -> None:
        self.synth = synth
        self.out_dir = out_dir
        self.aloud = aloud
        self.description = description
        self._n = 0
        self._speaking: asyncio.Future[None] | None = None

    @classmethod
    def create(cls, tts: Tts, console: Console, headless_dir: Path | None) -> Voice:
        """The voice `--tts` asks for, degraded to text with a one-line reason when needed."""
        if tts is Tts.NONE:
            return cls(None, None, False, "none (text only)")
        try:
            synth = AsyncSynthesizer(make_synthesizer(tts.value))
        except BackendUnavailableError as exc:
            console.warn(f"{exc}; the robot speaks in text only")
            return cls(None, None, False, "none (text only)")
        if headless_dir is not None:
            headless_dir.mkdir(parents=True, exist_ok=True)
            return cls(synth, headless_dir, False, f"{tts.value}, written to {headless_dir}")
        if default_player() is None:
            console.warn("no audio output found (aplay, paplay or play); the robot speaks in "
                         "text only")
            synth.close()
            return cls(None, None, False, "none (no audio output)")
        return cls(synth, None, True, f"{tts.value}, aloud")

    async def say(self, text: str) -> None:
        """Speak one sentence aloud, or write it to the next numbered WAV file."""
        if self.synth is None:
            return
        self._n += 1
        try:
            if self.out_dir is not None:
                slug = re.sub(r"[^a-z0-9]+", "_", text.lower()).strip("_")[:48]
                await self.synth.to_file(text, str(self.out_dir / f"{self._n:03d}_{slug}.wav"))
            elif self.aloud:
                await self.synth.speak(text)
        except BackendUnavailableError as exc:
            self.synth = None
            self.description = f"none ({exc})"

    def say_background(self, text: str) -> None:
        """Start saying `text` after what is being said now, and return at once.

        With a microphone the robot listens while it talks, so a person can cut it off.
        """
        previous = self._speaking

        async def chain() -> None:
            if previous is not None:
                await asyncio.gather(previous, return_exceptions=True)
            await self.say(text)

        self._speaking = asyncio.ensure_future(chain())

    def interrupt(self) -> None:
        """Barge-in: stop what is being said now."""
        if self.synth is not None:
            self.synth.cancel()

    def close(self) -> None:
        """Stop the synthesis thread."""
        if self.synth is not None:
            self.synth.close()

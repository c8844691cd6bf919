"""The robot's voice at run time: speak aloud, write WAVs in headless runs, or text only.

Aloud, pyttsx3 renders each sentence to a WAV and a PortAudio output device plays it (the
system default, or ``--speaker-device``), so barge-in cuts it off at once and each playback's
start and end are known (a ``voice`` event on the console). Without PortAudio or an output
device a player command (aplay, paplay, play) plays it. Whatever is missing (espeak-ng,
pyttsx3, any output) or goes away mid-run is said once in one line, and the robot carries on
in text: its words always appear on the console too.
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
                 description: str, console: Console | None = None,
                 player: object | None = None) -> None:
        self.synth = synth
        self.console = console
        self.player = player
        """The PortAudio player when one plays the voice (its `last` playback is reported)."""
        self.out_dir = out_dir
        self.aloud = aloud
        self.description = description
        self._n = 0
        self._generation = 0
        """Counts barge-ins: a sentence queued before the latest one is dropped."""
        self._speaking: asyncio.Future[None] | None = None

    @classmethod
    def create(cls, tts: Tts, console: Console, headless_dir: Path | None,
               speaker_device: str | None = None) -> Voice:
        """The voice `--tts` asks for, degraded to text with a one-line reason when needed.

        Raises:
            BadInputError: `speaker_device` names no output device.
        """
        if tts is Tts.NONE:
            return cls(None, None, False, "none (text only)")
        player = None if headless_dir is not None else _portaudio_player(speaker_device)
        try:
            synth = AsyncSynthesizer(make_synthesizer(tts.value, player=player))
        except BackendUnavailableError as exc:
            console.warn(f"{exc}; the robot speaks in text only")
            return cls(None, None, False, "none (text only)")
        if headless_dir is not None:
            headless_dir.mkdir(parents=True, exist_ok=True)
            return cls(synth, headless_dir, False, f"{tts.value}, written to {headless_dir}")
        if player is not None:
            name = getattr(getattr(player, "device", None), "name", "?")
            return cls(synth, None, True, f"{tts.value}, aloud on {name!r}", console, player)
        if default_player() is None:
            console.warn("no audio output found (aplay, paplay or play); the robot speaks in "
                         "text only")
            synth.close()
            return cls(None, None, False, "none (no audio output)")
        return cls(synth, None, True, f"{tts.value}, aloud", console)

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
                played = getattr(self.player, "reference", None)
                if played is not None:
                    played.said(text)
                await self.synth.speak(text)
                self._report(text)
        except BackendUnavailableError as exc:
            self.synth.close()
            self.synth = None
            self.description = f"none ({exc})"
            if self.console is not None:
                self.console.warn(f"{exc}; the robot speaks in text only")

    def _report(self, text: str) -> None:
        last = getattr(self.player, "last", None)
        if last is not None and self.console is not None:
            self.console.event("voice", "", text=text, start_s=round(last.start_s, 4),
                               end_s=round(last.end_s, 4), cut=last.cut)

    def say_background(self, text: str) -> None:
        """Start saying `text` after what is being said now, and return at once.

        With a microphone the robot listens while it talks, so a person can cut it off.
        """
        previous = self._speaking
        generation = self._generation

        async def chain() -> None:
            if previous is not None:
                await asyncio.gather(previous, return_exceptions=True)
            if generation == self._generation:  # not cut off while it waited its turn
                await self.say(text)
            elif self.console is not None and self.aloud:  # one voice event per sentence
                self.console.event("voice", "", text=text, cut=True, dropped=True)

        self._speaking = asyncio.ensure_future(chain())

    def interrupt(self) -> None:
        """Barge-in: stop what is being said now and drop what was queued (any thread)."""
        self._generation += 1
        if self.synth is not None:
            self.synth.cancel()

    def close(self) -> None:
        """Stop the synthesis thread."""
        if self.synth is not None:
            self.synth.close()


def _portaudio_player(device: str | None) -> object | None:
    """A PortAudio player on `device` (None: the default), or None without PortAudio/outputs.

    Raises:
        BadInputError: `device` names no output device.
    """
    try:
        from speech.sounddevice_backend import PortAudioPlayer  # the mic extra
    except ImportError:
        return None
    try:
        return PortAudioPlayer(device)
    except BackendUnavailableError:
        return None

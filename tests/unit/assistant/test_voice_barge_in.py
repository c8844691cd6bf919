"""Barge-in at the voice: what is queued is dropped, and a sentence being synthesised when the
person starts speaking never plays (fakes; the virtual-room tests run it for real)."""

from __future__ import annotations

import asyncio
import io
import sys
import threading
from pathlib import Path

from assistant.runtime.console import Console
from assistant.runtime.voice import Voice
from speech.synthesis import AsyncSynthesizer, Player


class Recorder:
    name = "fake"

    def __init__(self) -> None:
        self.spoken: list[str] = []
        self.release = threading.Event()

    def speak(self, text: str) -> None:
        self.release.wait(10)
        self.spoken.append(text)

    def to_file(self, text: str, path: str) -> None:
        raise AssertionError("not headless")

    def cancel(self) -> None:
        self.release.set()


def test_a_barge_in_drops_the_sentences_queued_before_it() -> None:
    synth = Recorder()
    voice = Voice(AsyncSynthesizer(synth), None, True, "fake", Console(True, out=io.StringIO()))

    async def main() -> None:
        voice.say_background("first")
        voice.say_background("second")
        voice.say_background("third")
        await asyncio.sleep(0.05)
        voice.interrupt()  # the person speaks during "first"
        voice.say_background("the reply")
        assert voice._speaking is not None
        await asyncio.wait_for(voice._speaking, 10)

    asyncio.run(main())
    voice.close()
    assert synth.spoken == ["first", "the reply"]


def test_a_player_asked_before_a_cancel_never_starts(tmp_path: Path) -> None:
    p = Player([sys.executable, "-c", "import time; time.sleep(30)"])
    since = p.epoch
    p.cancel()
    assert p.play(tmp_path / "x.wav", since) is False
    assert p.epoch == since + 1

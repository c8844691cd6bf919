import asyncio
import threading
import wave
from pathlib import Path

import pytest

from bus.errors import BackendUnavailableError
from speech.protocols import Synthesizer
from speech.synthesis import AsyncSynthesizer, Player, PromptCache, SilentSynthesizer


def test_prompt_cache_is_keyed_by_text_voice_rate_and_bounded() -> None:
    c = PromptCache(capacity=2)
    c.put(("hi", "en-us", 170), b"a")
    c.put(("hi", "en-gb", 170), b"b")
    assert c.get(("hi", "en-us", 170)) == b"a"
    assert c.get(("hi", "en-us", 150)) is None
    c.put(("yo", "en-us", 170), b"c")  # evicts the least recently used (en-gb)
    assert c.get(("hi", "en-gb", 170)) is None
    assert (c.hits, c.misses) == (1, 2)


def test_silent_synthesizer_writes_a_valid_empty_wav(tmp_path: Path) -> None:
    s = SilentSynthesizer()
    assert isinstance(s, Synthesizer) and s.name == "none"
    s.speak("hello")
    s.to_file("hello", str(tmp_path / "x.wav"))
    with wave.open(str(tmp_path / "x.wav")) as w:
        assert w.getnframes() == 0


class SlowSynth:
    name = "slow"

    def __init__(self) -> None:
        self.started = threading.Event()
        self.stop = threading.Event()
        self.threads: set[str] = set()

    def speak(self, text: str) -> None:
        self.threads.add(threading.current_thread().name)
        self.started.set()
        self.stop.wait(10)

    def to_file(self, text: str, path: str) -> None:
        self.threads.add(threading.current_thread().name)
        Path(path).write_text(text)

    def cancel(self) -> None:
        self.stop.set()


def test_async_wrapper_does_not_block_and_cancels(tmp_path: Path) -> None:
    synth = SlowSynth()
    wrapper = AsyncSynthesizer(synth)

    async def main() -> None:
        task = asyncio.create_task(wrapper.speak("a long sentence"))
        await asyncio.wait_for(asyncio.to_thread(synth.started.wait, 5), 5)
        ticks = 0
        for _ in range(3):  # the loop keeps running while speaking
            await asyncio.sleep(0)
            ticks += 1
        task.cancel()
        with pytest.raises(asyncio.CancelledError):
            await asyncio.wait_for(task, 5)
        assert synth.stop.is_set()  # barge-in reached the synthesiser
        await asyncio.wait_for(
            asyncio.gather(*(wrapper.to_file(f"t{i}", str(tmp_path / f"{i}.txt"))
                             for i in range(4))), 5)
        assert ticks == 3

    asyncio.run(main())
    wrapper.close()
    assert len(synth.threads) == 1  # every call ran on the one worker thread
    assert (tmp_path / "3.txt").read_text() == "t3"


def test_player_cancel_and_missing_player(tmp_path: Path) -> None:
    import sys

    p = Player([sys.executable, "-c", "import time; time.sleep(30)"])
    done: list[bool] = []
    t = threading.Thread(target=lambda: done.append(p.play(tmp_path / "x.wav")))
    t.start()
    assert p.started.wait(10)
    p.cancel()
    t.join(10)
    assert done == [False]
    with pytest.raises(BackendUnavailableError, match="no audio player"):
        q = Player([])
        q.command = None
        q.play(tmp_path / "x.wav")

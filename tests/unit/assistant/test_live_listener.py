"""`LiveListener` around `speech.live.listen`: one reader for the microphone whatever the main
loop does, and the switch to typed input when the microphone goes away (fakes for both)."""

from __future__ import annotations

import asyncio
import io
import queue
import threading
from collections.abc import Iterator

import numpy as np

from assistant.runtime.console import Console, LineSource
from assistant.runtime.listeners import LiveListener, TextListener
from bus.errors import DeviceLostError
from speech.protocols import (
    Audio,
    Expectation,
    Observation,
    ObservationKind,
    PromptKind,
    Recognition,
)
from speech.text_recognizer import TextRecognizer
from tests.fixtures.audio import VOCAB

REQUEST = Expectation(PromptKind.REQUEST)


class Mic:
    """Blocks pushed by the test; remembers which threads read it."""

    def __init__(self) -> None:
        self.blocks: queue.Queue[np.ndarray | None] = queue.Queue()
        self.readers: set[int] = set()
        self.lost = False

    def __iter__(self) -> Iterator[np.ndarray]:
        self.readers.add(threading.get_ident())
        while True:
            block = self.blocks.get()
            if block is None:
                raise DeviceLostError("the microphone 'fake' stopped delivering audio")
            yield block

    def push(self, seconds: float, level: float, rng: np.random.Generator) -> None:
        for _ in range(round(seconds / 0.03)):
            self.blocks.put(np.clip(rng.normal(0, level, 480), -32768, 32767).astype(np.int16)
                            if level else np.zeros(480, np.int16))


class Heard:
    name = "fake"

    def __init__(self) -> None:
        self.calls = 0

    def recognize(self, utterance: Audio | str, expect: Expectation) -> Recognition:
        self.calls += 1
        return Recognition(Observation.unknown(), "a coke", "fake")


def test_a_wait_cut_short_leaves_one_listen_whose_result_the_next_call_gets() -> None:
    mic, heard = Mic(), Heard()
    listener = LiveListener(mic, heard, Console(True, out=io.StringIO()))

    async def main() -> Recognition | None:
        first = asyncio.ensure_future(listener.opening())
        await asyncio.sleep(0.1)
        first.cancel()  # what the main loop does when a learning session ends
        rng = np.random.default_rng(0)
        mic.push(0.3, 0, rng)
        mic.push(0.6, 3000, rng)
        mic.push(0.6, 0, rng)
        rec = await asyncio.wait_for(listener.opening(), 10)
        await listener.close()
        mic.blocks.put(np.zeros(480, np.int16))  # lets the abandoned reader see its stop
        return rec

    rec = asyncio.run(main())
    assert rec is not None and rec.text == "a coke"
    assert heard.calls == 1
    assert len(mic.readers) == 1, "two threads read the microphone"


def test_a_lost_microphone_is_said_once_and_typed_lines_take_over() -> None:
    mic = Mic()
    err = io.StringIO()
    console = Console(True, out=io.StringIO(), err=err)

    async def main() -> list[Recognition | None]:
        typed = LineSource(io.StringIO("yes\nno\n"))
        listener = LiveListener(mic, Heard(), console,
                                fallback=TextListener(typed, TextRecognizer(VOCAB), console))
        mic.blocks.put(None)
        confirm = Expectation(PromptKind.CONFIRM, slot="item", value="coke")
        return [await asyncio.wait_for(listener.listen(confirm), 10) for _ in range(2)]

    first, second = asyncio.run(main())
    assert first is not None and first.observation.kind is ObservationKind.YES
    assert second is not None and second.observation.kind is ObservationKind.NO
    lines = err.getvalue().splitlines()
    assert lines == ["krr-assistant run: the microphone 'fake' stopped delivering audio; "
                     "carrying on with typed input"]

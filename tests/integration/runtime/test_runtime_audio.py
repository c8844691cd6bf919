"""A headless recorded-audio delivery through the real runtime: recordings synthesised with
espeak-ng at test time, heard by real pocketsphinx; real zenoh, real simulator process."""

from __future__ import annotations

import asyncio
import shutil
import wave
from pathlib import Path

import pytest
from runtime_harness import Captured, RuntimeProcess, watched_bus

from bus.messages import DialogTurn, TaskEvent
from speech.protocols import Vocabulary
from speech.recordings import synthesise_recordings

pytestmark = [pytest.mark.sim,
              pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="needs espeak-ng")]

VOCAB = Vocabulary(("coke", "coffee", "soda"), ("room1", "room2", "room3", "room4", "room5"),
                   ("john", "bob"))


def test_recorded_audio_delivery_end_to_end(tmp_path: Path) -> None:
    rec = tmp_path / "recordings"
    synthesise_recordings(rec, VOCAB, requests=[("coffee", "room5", "john")])
    out = tmp_path / "robot"

    async def main() -> tuple[int, Captured, RuntimeProcess]:
        async with watched_bus() as (port, got, _hub):
            rt = RuntimeProcess(["--audio", str(rec), "--truth",
                                 "item=coffee,room=room5,person=john", "--asr", "pocketsphinx",
                                 "--out", str(out)], port, tmp_path / "state")
            rt.argv.remove("--tts")
            rt.argv.remove("none")  # the robot's questions are written as WAV files
            await rt.start()
            rc = await rt.wait(timeout=300)
        return rc, got, rt

    rc, got, rt = asyncio.run(main())
    assert rc == 0, rt.stderr.decode()[-2000:]
    played = [d["file"] for d in rt.lines if d.get("event") == "played"]
    assert played[0].endswith("a coffee for john to room five.wav")
    heard = [d for d in rt.lines if d.get("event") == "heard"]
    assert heard[0]["slots"] == {"item": "coffee", "room": "room5", "person": "john"}
    outcome = next(d for d in rt.lines if d.get("event") == "outcome")
    assert outcome["served"] == ["coffee", "room5", "john"]
    assert any(isinstance(t, DialogTurn) for t in got.of("dialog"))
    assert [t.state for t in got.of("task") if isinstance(t, TaskEvent)][-1] in ("done",
                                                                                   "failed")
    said = sorted(out.glob("*.wav"))
    assert said, "the robot's questions are written as WAV files"
    with wave.open(str(said[0])) as w:
        assert w.getnframes() > w.getframerate() // 4  # real speech, not an empty file

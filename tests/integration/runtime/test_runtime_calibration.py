"""The measured channel round trip: `speech-eval --calibrate` on synthesised recordings, then
`run --audio --calibration` on the same recordings, heard by real pocketsphinx."""

from __future__ import annotations

import asyncio
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from runtime_harness import RuntimeProcess, watched_bus

pytestmark = pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="needs espeak-ng")

TRUTH = "item=coke,room=room2,person=bob"


def _cli(*argv: str) -> None:
    subprocess.run([sys.executable, "-m", "assistant.cli", *argv], check=True,
                   capture_output=True, timeout=300)


def test_a_calibration_measured_on_clean_recordings_asks_at_most_two_questions(
        tmp_path: Path) -> None:
    """pocketsphinx hears every clean recording right; with the channel measured on them the
    robot asks at most two questions of a fully named request (the assumed 70/85 channel asks
    six) and delivers the right thing."""
    rec, cal = tmp_path / "recordings", tmp_path / "pocketsphinx.json"
    _cli("speech-eval", str(rec), "--make-recordings")
    _cli("speech-eval", str(rec), "--asr", "pocketsphinx", "--calibrate", str(cal))

    async def main() -> RuntimeProcess:
        async with watched_bus() as (port, _got, _hub):
            rt = RuntimeProcess(["--audio", str(rec), "--truth", TRUTH, "--asr", "pocketsphinx",
                                 "--calibration", str(cal), "--sim", "grid"],
                                port, tmp_path / "state")
            await rt.start()
            assert await rt.wait(timeout=300) == 0, rt.stderr.decode()[-2000:]
        return rt

    rt = asyncio.run(main())
    start = next(d for d in rt.lines if "calibration" in d)
    assert start["asr"] == "pocketsphinx"
    assert start["calibration"].startswith(f"{cal} (measured on ")
    assert start["channel"]["value_accuracy"] > 0.9
    outcome = next(d for d in rt.lines if d.get("event") == "outcome")
    assert outcome["served"] == ["coke", "room2", "bob"] and outcome["fulfilled"] is not None
    assert outcome["questions"] <= 2, [d for d in rt.lines if d.get("event") == "say"]

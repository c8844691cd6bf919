"""pyttsx3 2.99's known Linux state bugs, each exercised for real through the wrapper."""

from __future__ import annotations

import threading
import wave
from pathlib import Path

import pytest

from speech.audio import read_wav
from speech.vad import find_utterance
from tests.fixtures.audio import HAVE_ESPEAK

pytestmark = pytest.mark.skipif(not HAVE_ESPEAK, reason="espeak-ng not installed")


@pytest.fixture(scope="module")
def synth():  # type: ignore[no-untyped-def]
    from speech.pyttsx3_backend import Pyttsx3Synthesizer

    s = Pyttsx3Synthesizer(voice="en-us", rate=170)
    yield s
    s.close()


def seconds(path: Path) -> float:
    with wave.open(str(path)) as w:
        return w.getnframes() / w.getframerate()


def speech_s(path: Path) -> float:
    a = read_wav(path)
    u = find_utterance(a.samples, a.sample_rate)
    return 0.0 if u is None else (u.end - u.start) / a.sample_rate


def test_a_file_after_another_file_is_not_empty(synth, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    synth.to_file("Which item is it?", str(tmp_path / "a.wav"))
    synth.to_file("Should I deliver to office two?", str(tmp_path / "b.wav"))
    assert seconds(tmp_path / "a.wav") > 0.5
    assert seconds(tmp_path / "b.wav") > seconds(tmp_path / "a.wav")


def test_two_texts_back_to_back_are_both_synthesised(synth, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    short, long = "yes", "please deliver a cup of coffee to room three for john"
    synth.to_file(short, str(tmp_path / "s.wav"))
    synth.to_file(long, str(tmp_path / "l.wav"))
    assert 0.2 < speech_s(tmp_path / "s.wav") < 1.0
    assert speech_s(tmp_path / "l.wav") > 2.0


def test_empty_text_does_not_repeat_the_previous_one(synth, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    synth.to_file("how can I help you", str(tmp_path / "x.wav"))
    calls = synth.calls
    synth.to_file("", str(tmp_path / "e.wav"))
    synth.to_file("   ", str(tmp_path / "e2.wav"))
    assert seconds(tmp_path / "e.wav") == 0.0 and seconds(tmp_path / "e2.wav") == 0.0
    synth.speak("")  # nothing to say: returns at once, engine untouched
    assert synth.calls == calls


def test_calls_from_several_threads_all_succeed(synth, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    errors: list[BaseException] = []
    texts = [f"delivery number {n} for bob" for n in ("one", "two", "three", "four", "five")]

    def work(i: int) -> None:
        try:
            synth.to_file(texts[i], str(tmp_path / f"t{i}.wav"))
        except BaseException as exc:
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(len(texts))]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    assert errors == []
    assert all(seconds(tmp_path / f"t{i}.wav") > 1.0 for i in range(len(texts)))


def test_prompts_are_cached_by_text_voice_rate(synth, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    calls = synth.calls
    synth.to_file("Is this delivery for Alice?", str(tmp_path / "1.wav"))
    synth.to_file("Is this delivery for Alice?", str(tmp_path / "2.wav"))
    assert synth.calls == calls + 1
    assert (tmp_path / "1.wav").read_bytes() == (tmp_path / "2.wav").read_bytes()


def test_speaking_plays_and_can_be_cancelled(tmp_path: Path) -> None:
    import sys

    from speech.pyttsx3_backend import Pyttsx3Synthesizer

    slow_player = [sys.executable, "-c", "import time; time.sleep(30)"]
    s = Pyttsx3Synthesizer(player=slow_player)
    t = threading.Thread(target=s.speak, args=("a long sentence that takes a while",))
    t.start()
    assert s.player.started.wait(30)
    s.cancel()  # barge-in
    t.join(30)
    assert not t.is_alive()
    s.close()


def test_stdout_stays_clean(synth, tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:  # type: ignore[no-untyped-def]
    synth.to_file("nothing printed please", str(tmp_path / "q.wav"))
    assert capfd.readouterr().out == ""


def test_many_fresh_engines_in_a_row_do_not_crash_the_process() -> None:
    """espeak-ng calls the driver's ctypes thunk from its own thread; pyttsx3 frees the thunk
    whenever a driver is built or collected. Without the wrapper's guard this crashed a run in
    CI with SIGSEGV, and 300 uncached utterances crashed 3 of 4 runs here. A child process, so
    a crash is a failed assertion, not a dead test session."""
    import subprocess
    import sys

    script = (
        "from speech.pyttsx3_backend import Pyttsx3Synthesizer\n"
        "from speech.synthesis import PromptCache\n"
        "s = Pyttsx3Synthesizer(cache=PromptCache(capacity=1))\n"
        "n = sum(len(s.synthesise(f'delivery number {i} to room five')) > 44 for i in range(200))\n"
        "s.close()\n"
        "print(n)\n"
    )
    done = subprocess.run([sys.executable, "-X", "faulthandler", "-c", script],
                          capture_output=True, text=True, timeout=300,
                          cwd=Path(__file__).resolve().parents[2])
    assert done.returncode == 0, done.stderr[-1500:]
    assert done.stdout.split() == ["200"]
    assert "Exception ignored" not in done.stderr, done.stderr[-1500:]

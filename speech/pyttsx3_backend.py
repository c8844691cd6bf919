"""pyttsx3 synthesiser (the only pyttsx3 importer), espeak-ng driver, wrapped against its bugs.

pyttsx3 2.99's espeak driver keeps state between calls: after `save_to_file` a later `say`
writes to the old file (or an empty one); `say` twice before `runAndWait` speaks only the last
text; an empty `runAndWait` repeats the previous text; two threads get "run loop already
started"; and it prints "Audio saved to ..." on stdout. This wrapper makes none of that
reachable:

* every call runs on one private worker thread (no run loop is ever entered twice);
* every call builds a fresh engine and driver (the previous one is destroyed and collected
  first, since a late garbage-collected driver would unhook the new one's callback), queues
  exactly one utterance with `save_to_file` and runs it;
* empty text writes an empty WAV without touching the engine;
* speaking is synthesis to a file plus playback by a `speech.synthesis.WavPlayer` (a PortAudio
  device at run time, else a player command), so it can be cancelled (barge-in) and never
  depends on the driver's `aplay` call;
* synthesised prompts are cached by (text, voice, rate).

One more, a crash rather than a state bug: espeak-ng's retrieval mode calls the driver's ctypes
callback from its own thread, and pyttsx3 frees that callback's thunk whenever a driver is
built or collected (`SetSynthCallback` replaces a module global). Freed while espeak's thread
is still returning through it, the process dies with SIGSEGV. So each run
waits for espeak to finish (`Synchronize`) and the last thunks are kept alive here.
"""

from __future__ import annotations

import gc
import io
import os
import tempfile
import threading
import wave
from collections import deque
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from bus.errors import BackendUnavailableError
from speech.synthesis import Player, PromptCache, WavPlayer, write_silent_wav

try:
    import pyttsx3
    import pyttsx3.drivers._espeak as _espeak_lib
    import pyttsx3.drivers.espeak as _espeak_driver
except (ImportError, OSError) as exc:  # libespeak-ng missing raises OSError from ctypes
    pyttsx3 = None
    _espeak_driver = None
    _espeak_lib = None
    _IMPORT_ERROR: str | None = " ".join(str(exc).split())
else:
    _IMPORT_ERROR = None
    # The driver announces every saved file with print(); keep stdout clean for --json.
    _espeak_driver.print = lambda *args, **kwargs: None


SYNTH_ATTEMPTS = 3
"""Fresh-engine runs tried before an utterance counts as failed."""

_KEPT_CALLBACKS: deque[object] = deque(maxlen=64)
"""The ctypes thunks of recent drivers, never freed while espeak's thread may be in one."""


def _has_frames(data: bytes) -> bool:
    """True when `data` is a WAV file holding at least one sample frame."""
    try:
        with wave.open(io.BytesIO(data)) as w:
            return bool(w.getnframes() > 0)
    except (wave.Error, EOFError):
        return False


class Pyttsx3Synthesizer:
    """Speaks or writes one utterance at a time through pyttsx3's espeak-ng driver."""

    name = "pyttsx3"

    def __init__(self, voice: str | None = None, rate: int | None = None,
                 player: Sequence[str] | WavPlayer | None = None,
                 cache: PromptCache | None = None) -> None:
        """Check espeak-ng and start the worker thread.

        Args:
            voice: espeak-ng voice name (None: "en-us").
            rate: Words per minute (None: 170).
            player: A `WavPlayer` (a PortAudio device's), or a command that plays a WAV
                (None: autodetect aplay/paplay/play).
            cache: Prompt cache (None: a new one).

        Raises:
            BackendUnavailableError: pyttsx3 or the espeak-ng library is missing.
        """
        if pyttsx3 is None:
            raise BackendUnavailableError(
                f"pyttsx3/espeak-ng unavailable ({_IMPORT_ERROR}); install espeak-ng or use "
                "--tts none"
            )
        self.voice = voice or "en-us"
        self.rate = int(rate or 170)
        self.cache = cache or PromptCache()
        self.player: WavPlayer = (Player(player) if player is None or isinstance(player, Sequence)
                                  else player)
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="pyttsx3")
        self._speak_lock = threading.Lock()
        self.calls = 0
        self._pool.submit(self._probe).result()

    def _probe(self) -> None:
        try:
            self._synthesise_now("test")
        except (RuntimeError, OSError, ValueError) as exc:
            raise BackendUnavailableError(
                f"pyttsx3: espeak-ng does not work ({' '.join(str(exc).split())}); use --tts none"
            ) from None

    def _synthesise_now(self, text: str) -> bytes:
        # Runs on the worker thread only.
        gc.collect()  # a stale driver collected later would unhook this engine's callback
        engine = pyttsx3.Engine("espeak")
        _KEPT_CALLBACKS.append(_espeak_lib.SynthCallback)  # this driver's thunk
        fd, tmp = tempfile.mkstemp(suffix=".wav")
        os.close(fd)
        try:
            engine.setProperty("voice", self.voice)
            engine.setProperty("rate", self.rate)
            engine.save_to_file(text, tmp)
            engine.runAndWait()
            _espeak_lib.Synchronize()  # espeak's thread is out of the callback before it goes
            data = Path(tmp).read_bytes()
        finally:
            Path(tmp).unlink(missing_ok=True)
            del engine
            gc.collect()
        self.calls += 1
        return data

    def synthesise(self, text: str) -> bytes:
        """WAV bytes of one utterance (cached; empty text gives a WAV with no samples)."""
        clean = " ".join(text.split())
        if not clean:
            buf = io.BytesIO()
            with wave.open(buf, "wb") as w:
                w.setnchannels(1)
                w.setsampwidth(2)
                w.setframerate(22050)
            return buf.getvalue()
        key = (clean, self.voice, self.rate)
        cached = self.cache.get(key)
        if cached is not None:
            return cached
        for _ in range(SYNTH_ATTEMPTS):
            data = self._pool.submit(self._synthesise_now, clean).result()
            if _has_frames(data):
                self.cache.put(key, data)
                return data
        # espeak's driver now and then finishes a run without writing the file: each try uses
        # a fresh engine, and an empty file is never returned or cached.
        raise BackendUnavailableError(
            f"pyttsx3 wrote no audio for {clean[:40]!r} in {SYNTH_ATTEMPTS} tries; use --tts none")

    def to_file(self, text: str, path: str) -> None:
        """Write the spoken text to a WAV file (atomically)."""
        target = Path(path)
        if not " ".join(text.split()):
            write_silent_wav(target, 22050)
            return
        data = self.synthesise(text)
        tmp = target.with_name(target.name + ".part")
        tmp.write_bytes(data)
        tmp.replace(target)

    def speak(self, text: str) -> None:
        """Speak aloud and return when done or cancelled (one utterance at a time)."""
        if not " ".join(text.split()):
            return
        since = self.player.epoch  # a barge-in while this is synthesised cancels it too
        data = self.synthesise(text)
        with self._speak_lock:
            fd, tmp = tempfile.mkstemp(suffix=".wav")
            os.close(fd)
            try:
                Path(tmp).write_bytes(data)
                self.player.play(tmp, since)
            finally:
                Path(tmp).unlink(missing_ok=True)

    def cancel(self) -> None:
        """Barge-in: stop the playback in progress."""
        self.player.cancel()

    def close(self) -> None:
        """Stop the worker thread."""
        self.cancel()
        self._pool.shutdown(wait=True)

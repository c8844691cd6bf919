"""Sound devices through PortAudio (the only sounddevice importer): list, listen, play.

* `list_devices` and `find_device` name the machine's input and output devices; a device is
  given by index or by (a unique part of) its name, and None means the system default.
* `MicrophoneSource` is an iterable of 16 kHz mono int16 blocks from an input device. A device
  that cannot record 16 kHz mono is recorded at its own rate (and channel count) and converted
  here; a device that goes away mid-run (unplugged, its sound server killed) ends the iteration
  with `DeviceLostError` instead of an endless stream of nothing.
* `PortAudioPlayer` plays WAV files on an output device from a callback: `cancel()` (barge-in)
  aborts the stream, which drops what is buffered, so the sound stops within one callback
  period; each playback's start and end on the monotonic clock are kept (`last`), and each
  playback is told to its `reference` (`speech.echo_gate.PlayedAudio`), so the listener can
  tell the robot's echo from the person.
* A `MicrophoneSource` block's recording time is `block_time_s` once it was yielded.

PortAudio's ALSA host API prints its own diagnostics on stderr when a device fails; they are
not ours to silence. Our errors are one line each.
"""

from __future__ import annotations

import contextlib
import math
import queue
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
from scipy.signal import firwin, lfilter, resample_poly

from bus.errors import BackendUnavailableError, BadInputError, DeviceLostError
from speech.audio import TARGET_RATE, decode_wav
from speech.echo_gate import PlayedAudio

try:
    import sounddevice
except (ImportError, OSError) as exc:  # PortAudio missing raises OSError at import
    sounddevice = None
    _IMPORT_ERROR: str | None = " ".join(str(exc).split())
else:
    _IMPORT_ERROR = None

Kind = Literal["input", "output"]

STALL_S = 2.0
"""An open input stream that delivers nothing for this long counts as gone."""


@dataclass(frozen=True, slots=True)
class Device:
    """One PortAudio device, as `krr-assistant devices` lists it."""

    index: int
    name: str
    host_api: str
    inputs: int
    """Input channels (0: not an input device)."""
    outputs: int
    """Output channels (0: not an output device)."""
    default_rate: float
    """The device's own sample rate, Hz."""
    default_input: bool
    default_output: bool


def _lib() -> Any:
    if sounddevice is None:
        raise BackendUnavailableError(
            f"sound devices unavailable ({_IMPORT_ERROR}); install PortAudio (e.g. 'apt-get "
            "install libportaudio2') and the mic extra")
    return sounddevice


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


def list_devices() -> list[Device]:
    """Every input and output device PortAudio sees (an empty list when there are none).

    Raises:
        BackendUnavailableError: sounddevice or PortAudio is missing.
    """
    sd = _lib()
    apis = [str(a["name"]) for a in sd.query_hostapis()]
    default_in, default_out = (int(i) for i in sd.default.device)
    return [Device(int(d["index"]), str(d["name"]), apis[int(d["hostapi"])],
                   int(d["max_input_channels"]), int(d["max_output_channels"]),
                   float(d["default_samplerate"]), int(d["index"]) == default_in,
                   int(d["index"]) == default_out)
            for d in sd.query_devices()]


def find_device(spec: str | None, kind: Kind) -> Device:
    """The device `--mic-device` / `--speaker-device` names (None: the system default).

    Args:
        spec: An index, a device's name or a part of it that names one device only.
        kind: "input" or "output".

    Raises:
        BadInputError: No such device, or the name fits several (one line listing them).
        BackendUnavailableError: No device of that kind at all (or no PortAudio).
    """
    devices = [d for d in list_devices() if (d.inputs if kind == "input" else d.outputs) > 0]
    option = "--mic-device" if kind == "input" else "--speaker-device"
    if not devices:
        what = "microphone" if kind == "input" else "loudspeaker"
        raise BackendUnavailableError(f"no {what} found (no {kind} sound device)")
    if spec is None:
        default = [d for d in devices if (d.default_input if kind == "input"
                                          else d.default_output)]
        return default[0] if default else devices[0]
    have = "; ".join(f"{d.index} {d.name!r}" for d in devices)
    text = spec.strip()
    if text.isdigit():
        found = [d for d in devices if d.index == int(text)]
    else:
        found = ([d for d in devices if d.name.lower() == text.lower()]
                 or [d for d in devices if text.lower() in d.name.lower()])
    if len(found) == 1:
        return found[0]
    why = "names several" if found else "is not"
    raise BadInputError(f"{option} {spec!r} {why} an {kind} device (the {kind}s: {have})")


class StreamResampler:
    """Converts a stream of blocks from one rate to another, state carried across blocks.

    An anti-aliasing low-pass (a 63-tap FIR at 0.45 of the lower rate) runs with its state
    kept, then samples are picked by linear interpolation at a phase that is carried too, so
    block boundaries leave no clicks for the VAD to hear.
    """

    def __init__(self, rate_in: float, rate_out: float) -> None:
        """Convert from `rate_in` to `rate_out` (Hz)."""
        self.step = float(rate_in) / float(rate_out)
        cutoff = 0.9 * min(rate_in, rate_out) / 2.0
        self._taps = firwin(63, cutoff, fs=rate_in)
        self._zi = np.zeros(len(self._taps) - 1)
        self._pos = 0.0
        """Where the next output sample falls, in input samples from the held sample."""
        self._held = np.zeros(1)
        """The last filtered input sample of the previous block."""

    def push(self, block: npt.NDArray[Any]) -> npt.NDArray[np.int16]:
        """The output samples that `block` (mono, any numeric type) completes."""
        x = np.asarray(block, dtype=np.float64).reshape(-1)
        y, self._zi = lfilter(self._taps, 1.0, x, zi=self._zi)
        data = np.concatenate([self._held, y])
        last = len(data) - 1
        count = max(0, math.floor((last - self._pos) / self.step) + 1)
        at = self._pos + self.step * np.arange(count)
        out = np.interp(at, np.arange(len(data)), data)
        self._pos = (self._pos + self.step * count) - last
        self._held = data[-1:]
        pcm: npt.NDArray[np.int16] = np.clip(np.round(out), -32768, 32767).astype(np.int16)
        return pcm


def _input_format(sd: Any, device: Device) -> tuple[float, int]:
    """The (rate, channels) to record `device` at: 16 kHz mono where it can, else its own."""
    tried: list[str] = []
    channels = min(2, device.inputs)
    for rate, ch in ((TARGET_RATE, 1), (device.default_rate, 1), (device.default_rate, channels)):
        try:
            sd.check_input_settings(device=device.index, samplerate=rate, channels=ch,
                                    dtype="int16")
            return float(rate), ch
        except Exception as exc:  # PortAudioError and ValueError: the format is refused
            tried.append(f"{rate:.0f} Hz x{ch}: {_one_line(exc)}")
    raise BackendUnavailableError(f"microphone {device.name!r} records neither 16 kHz mono "
                                  f"nor its own rate ({'; '.join(tried)})")


class MicrophoneSource:
    """16 kHz mono int16 blocks from an input device (see the module docstring)."""

    def __init__(self, device: str | None = None, block_s: float = 0.03,
                 max_blocks: int = 200, stall_s: float = STALL_S) -> None:
        """Open the input stream and start recording.

        Args:
            device: Index or (part of the) name; None: the system default.
            block_s: Seconds per block.
            max_blocks: Blocks kept while the reader is busy; newer audio is dropped beyond.
            stall_s: Seconds without a block after which the device counts as gone.

        Raises:
            BackendUnavailableError: No PortAudio, no input device, or it cannot be opened.
            BadInputError: `device` names no input device.
        """
        sd = _lib()
        self.device = find_device(device, "input")
        self.rate, self.channels = _input_format(sd, self.device)
        self._resampler = (None if self.rate == TARGET_RATE
                           else StreamResampler(self.rate, TARGET_RATE))
        self.stall_s = stall_s
        self._queue: queue.Queue[tuple[float, npt.NDArray[np.int16]]] = queue.Queue(
            maxsize=max_blocks)
        self._closing = False
        self._finished = threading.Event()
        self.block_time_s: float | None = None
        """When the first sample of the block yielded last was recorded (monotonic)."""
        rate = self.rate

        def callback(indata: Any, frames: int, when: Any, status: Any) -> None:
            now = time.monotonic()
            age = float(getattr(when, "currentTime", 0.0)
                        - getattr(when, "inputBufferAdcTime", 0.0))
            recorded = now - (age if 0.0 < age < 1.0 else frames / rate)
            # When the reader falls behind, new audio is dropped rather than blocking PortAudio.
            with contextlib.suppress(queue.Full):
                self._queue.put_nowait((recorded, np.array(indata, dtype=np.int16)))

        try:
            self._stream = sd.InputStream(
                samplerate=self.rate, channels=self.channels, dtype="int16",
                device=self.device.index, blocksize=round(block_s * self.rate),
                callback=callback, finished_callback=self._finished.set)
            self._stream.start()
        except Exception as exc:  # PortAudioError and friends have no common base we can name
            raise BackendUnavailableError(
                f"microphone: cannot open {self.device.name!r} ({_one_line(exc)})") from None

    def drain(self) -> int:
        """Drop the blocks recorded so far (before anyone listened); how many were dropped."""
        n = 0
        with contextlib.suppress(queue.Empty):
            while True:
                self._queue.get_nowait()
                n += 1
        return n

    def _mono16k(self, block: npt.NDArray[np.int16]) -> npt.NDArray[np.int16]:
        mono = block[:, 0] if block.shape[1] == 1 else block.mean(axis=1)
        if self._resampler is None:
            return np.asarray(mono, dtype=np.int16)
        return self._resampler.push(mono)

    def __iter__(self) -> Iterator[npt.NDArray[np.int16]]:
        """Blocks as they arrive; ends when closed.

        Raises:
            DeviceLostError: The device stopped (its stream ended by itself, or went silent
                for `stall_s`).
        """
        waited = 0.0
        while not self._closing:
            try:
                recorded, block = self._queue.get(timeout=0.1)
            except queue.Empty:
                waited += 0.1
                if self._closing:
                    return
                if self._finished.is_set() or waited >= self.stall_s:
                    raise DeviceLostError(
                        f"the microphone {self.device.name!r} stopped delivering audio") from None
                continue
            waited = 0.0
            self.block_time_s = recorded
            yield self._mono16k(block)

    def close(self) -> None:
        """Stop and close the input stream (iteration then ends)."""
        self._closing = True
        with contextlib.suppress(Exception):  # a vanished device fails to stop: it is stopped
            self._stream.stop()
            self._stream.close()


@dataclass(frozen=True, slots=True)
class Playback:
    """When one playback was heard, on the monotonic clock (seconds)."""

    start_s: float
    """When its first sample reached the device (callback time plus the output latency)."""
    end_s: float
    """When it ended or was cut off."""
    cut: bool
    """True when `cancel()` stopped it."""


class PortAudioPlayer:
    """Plays WAV files on an output device; `cancel()` stops the current one at once.

    One playback at a time (callers serialise, as `Pyttsx3Synthesizer.speak` does). Meets the
    interface of `speech.synthesis.Player`: ``play(path) -> bool`` and ``cancel()``.
    """

    def __init__(self, device: str | None = None, latency_s: float = 0.05) -> None:
        """Choose the output device (None: the system default).

        Raises:
            BackendUnavailableError: No PortAudio or no output device.
            BadInputError: `device` names no output device.
        """
        self._sd = _lib()
        self.device = find_device(device, "output")
        self.latency_s = latency_s
        self.epoch = 0
        """Counts `cancel()` calls: a playback asked for before the latest one never starts."""
        self._wake = threading.Event()
        self.last: Playback | None = None
        """The latest playback's timing (None before the first)."""
        self.reference = PlayedAudio()
        """Every playback's sound and timing, for the listener's echo gate."""

    def _rate_for(self, rate: int) -> int:
        try:
            self._sd.check_output_settings(device=self.device.index, samplerate=rate,
                                           channels=1, dtype="int16")
            return rate
        except Exception:  # the device does not take this rate: resample to its own
            return round(self.device.default_rate)

    def play(self, path: str | Path, since: int | None = None) -> bool:
        """Play a WAV file to the end; False when cancelled.

        `since` is the `epoch` when the caller decided to play (before synthesising): a
        `cancel()` after that stops this playback too, even before it began.

        Raises:
            DeviceLostError: The device failed to open or stopped mid-playback.
            AudioError: The file is not a usable WAV.
        """
        data = Path(path).read_bytes()
        audio = _wav_samples(data, str(path))
        return self.play_samples(*audio, since=since)

    def play_samples(self, samples: npt.NDArray[np.int16], rate: int,
                     since: int | None = None) -> bool:
        """Play mono int16 samples at `rate` Hz (see `play`)."""
        epoch = self.epoch if since is None else since
        if epoch != self.epoch:  # cut off before it began
            now = time.monotonic()
            self.last = Playback(now, now, True)
            return False
        out_rate = self._rate_for(rate)
        if out_rate != rate:
            g = math.gcd(out_rate, rate)
            samples = np.clip(resample_poly(samples.astype(np.float64), out_rate // g,
                                            rate // g), -32768, 32767).astype(np.int16)
        self._wake.clear()
        pos = 0
        first: list[float] = []
        completed = threading.Event()
        finished = threading.Event()
        sd = self._sd

        def callback(out: Any, frames: int, when: Any, status: Any) -> None:
            nonlocal pos
            if not first:
                first.append(time.monotonic()
                             + max(0.0, when.outputBufferDacTime - when.currentTime))
                self.reference.started(first[0], samples, out_rate)
            if self.epoch != epoch:
                raise sd.CallbackAbort
            chunk = samples[pos:pos + frames]
            pos += frames
            out[:len(chunk), 0] = chunk
            out[len(chunk):] = 0
            if len(chunk) < frames:
                completed.set()
                raise sd.CallbackStop

        try:
            stream = sd.OutputStream(samplerate=out_rate, channels=1, dtype="int16",
                                     device=self.device.index, latency=self.latency_s,
                                     callback=callback, finished_callback=finished.set)
            with stream:
                while not finished.is_set():
                    self._wake.wait(0.01)
                    if self.epoch != epoch:
                        stream.abort()  # drops what is buffered: silence within a period
                        break
        except Exception as exc:  # PortAudioError: the device is gone or refuses
            raise DeviceLostError(f"the loudspeaker {self.device.name!r} failed "
                                  f"({_one_line(exc)})") from None
        cut = self.epoch != epoch
        end = time.monotonic()
        self.reference.ended(end)
        self.last = Playback(first[0] if first else end, end, cut)
        if not cut and not completed.is_set():
            raise DeviceLostError(f"the loudspeaker {self.device.name!r} stopped mid-sentence")
        return not cut

    def cancel(self) -> None:
        """Barge-in: stop the playback in progress, and any asked for before now (any thread)."""
        self.epoch += 1
        self._wake.set()


def _wav_samples(data: bytes, name: str) -> tuple[npt.NDArray[np.int16], int]:
    """Mono int16 samples of a WAV at its own rate (espeak-ng writes 22050 Hz mono)."""
    import io
    import wave

    with contextlib.suppress(Exception), wave.open(io.BytesIO(data)) as w:
        if w.getsampwidth() == 2 and w.getnchannels() == 1:
            raw = w.readframes(w.getnframes())
            return np.frombuffer(raw, dtype=np.int16).copy(), int(w.getframerate())
    audio = decode_wav(data, name)  # anything else: as 16 kHz mono (raises AudioError)
    return audio.samples, TARGET_RATE

"""Builds the runtime from its settings: console, brain, bus, listener, voice; then runs it."""

from __future__ import annotations

import asyncio
import io
from collections.abc import Awaitable, Callable
from typing import TextIO

import numpy as np

from assistant.runtime.app import Runtime
from assistant.runtime.console import Console, LineSource
from assistant.runtime.listeners import LiveListener, RecordingListener, TextListener
from assistant.runtime.session import Listener
from assistant.runtime.settings import RunSettings
from assistant.runtime.voice import Voice
from assistant.runtime.wiring import Brain, channel_of
from bus.config import ZenohConfig
from bus.errors import BackendUnavailableError, BadInputError
from bus.zenoh_transport import ZenohTransport
from speech.backends import make_recognizer
from speech.frontend import AudioFrontend
from speech.live import MicrophoneSource
from speech.protocols import Recognition, Recognizer
from speech.recordings import RecordingSet

Openings = Callable[[], Awaitable[Recognition | None]]


def bus_config(settings: RunSettings) -> ZenohConfig:
    """The runtime's zenoh settings: the user's file, or the loopback hub on `bus_port`."""
    if settings.zenoh_config is not None:
        return ZenohConfig.from_file(settings.zenoh_config)
    return ZenohConfig.loopback(settings.bus_port)


def _script_lines(settings: RunSettings) -> LineSource:
    assert settings.script is not None
    try:
        text = settings.script.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise BadInputError(f"--script {settings.script}: cannot read ({exc})") from None
    return LineSource(io.StringIO(text))  # read like a person typing, as fast as it goes


def _recorded(settings: RunSettings, brain: Brain, console: Console
              ) -> tuple[RecordingListener, Openings, str]:
    """The headless recorded-audio person and the recogniser that hears it."""
    assert settings.audio_dir is not None
    vocab = brain.kb.vocabulary
    recordings = RecordingSet.load(settings.audio_dir, vocab)
    recognizer = make_recognizer(settings.asr, vocab, settings.vosk_model)
    rng = np.random.default_rng(settings.common.seed)
    listener = RecordingListener(recordings, AudioFrontend(recognizer), console, rng)
    requests = [tuple(r) if isinstance(r, tuple) else (r.item, r.room, r.person)
                for r in brain.kb.requests()]
    prior = brain.kb.request_prior()
    if settings.truth is not None and settings.truth not in requests:
        raise BadInputError(f"--truth {','.join(settings.truth)}: not a request the knowledge "
                            f"base knows (items {', '.join(vocab.items)}; rooms "
                            f"{', '.join(vocab.rooms)}; persons {', '.join(vocab.persons)})")
    left = [settings.deliveries]

    async def opening() -> Recognition | None:
        if left[0] <= 0:
            return None
        left[0] -= 1
        truth = settings.truth or requests[int(rng.choice(len(requests), p=prior))]
        listener.truth = (str(truth[0]), str(truth[1]), str(truth[2]))
        console.event("truth", f"  [the person wants: {' '.join(listener.truth)}]",
                      truth=list(listener.truth))
        return await listener.opening()

    return listener, opening, recognizer.name


def _microphone(settings: RunSettings, brain: Brain, console: Console
                ) -> tuple[MicrophoneSource, Recognizer] | None:
    """The microphone and its recogniser, or None (said in one line) to carry on in text."""
    try:
        recognizer = make_recognizer(settings.asr, brain.kb.vocabulary, settings.vosk_model)
        return MicrophoneSource(), recognizer
    except BackendUnavailableError as exc:
        console.warn(f"{exc}; carrying on in text")
        return None


async def run_runtime(settings: RunSettings, stdin: TextIO) -> int:
    """Run `krr-assistant run` to its end and return the exit code."""
    console = Console(settings.common.json)
    console.info("loading the knowledge base and solving the dialog policy")
    brain = await asyncio.to_thread(Brain.load, settings)
    lines: LineSource | None = None
    openings: Openings | None = None
    listener: Listener
    say: Callable[[str], object]
    mic = _microphone(settings, brain, console) if settings.input == "mic" else None
    if settings.input == "mic" and mic is None:
        brain.params = channel_of("text")  # the fallback to typed input, before the first solve
    await asyncio.to_thread(brain.rebuild_policy)
    if settings.input == "audio":
        listener, openings, asr = _recorded(settings, brain, console)
        voice = Voice.create(settings.tts, console, settings.out_dir)
        say = voice.say
    elif mic is not None:
        blocks, recognizer = mic
        voice = Voice.create(settings.tts, console, None)
        live = LiveListener(blocks, recognizer, console, on_speech_start=voice.interrupt)
        listener, openings, asr = live, live.opening, recognizer.name
        say = voice.say_background
    else:
        lines = _script_lines(settings) if settings.input == "script" else LineSource(stdin)
        lines.start()
        listener = TextListener(lines, brain.text, console, echo=settings.input == "script")
        asr = "text"
        voice = Voice.create(settings.tts if settings.input != "script" else "none", console,
                             None)
        say = voice.say
    console.info(f"map {brain.office.name}, knowledge base v{brain.kb.version}, "
                 f"{len(brain.kb.requests())} requests; speech in: {asr}; "
                 f"voice: {voice.description}")
    try:
        async with await ZenohTransport.open(bus_config(settings)) as bus:
            runtime = Runtime(settings, bus, brain, console, lines, listener, say=say,
                              openings=openings)
            return await runtime.run()
    finally:
        voice.close()

"""Builds the runtime from its settings, then runs it.

Console, knowledge, learning, bus, listener and voice are made here, each random part with its
own stream of the one `SeedSequence` of `run` (`assistant.seeds.Streams`).
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import io
from collections.abc import Awaitable, Callable
from typing import Any, TextIO

import numpy as np

from assistant.runtime.app import Runtime
from assistant.runtime.console import Console, LineSource
from assistant.runtime.knowledge import RobotKnowledge
from assistant.runtime.learning import FIRST_EPISODES, LEARN_CHUNK, IdleLearning
from assistant.runtime.listeners import LiveListener, RecordingListener, TextListener
from assistant.runtime.session import Listener
from assistant.runtime.settings import InputMode, RunSettings, Tts
from assistant.runtime.voice import Voice
from assistant.runtime.wiring import channel_of, channel_text, speech_channel
from assistant.seeds import Streams
from bus.config import ZenohConfig
from bus.errors import BackendUnavailableError, BadInputError
from bus.zenoh_transport import ZenohTransport
from reasoning.kb import KnowledgeBase
from reasoning.learning import IdleLearner, LearnConfig
from sim_world.office_map import load_map
from speech.backends import make_recognizer
from speech.echo_gate import EchoGate
from speech.frontend import AudioFrontend
from speech.protocols import Recognition, Recognizer
from speech.recordings import RecordingSet

Openings = Callable[[], Awaitable[Recognition | None]]


def bus_config(settings: RunSettings) -> ZenohConfig:
    """The runtime's zenoh settings: the user's file, ``--connect`` endpoints or the 7447 hub.

    Raises:
        ConfigError: ``--client`` without ``--connect`` (`ZenohConfig.from_options`).
    """
    return ZenohConfig.from_options(settings.zenoh_config, settings.connect,
                                    client=settings.client, port=settings.bus_port)


def load_knowledge(settings: RunSettings, streams: Streams
                   ) -> tuple[RobotKnowledge, IdleLearning | None, IdleLearner | None]:
    """Load map and knowledge base (blocking), with the idle learning and first practice.

    Learning and first practice are None with ``--no-learn``. No policy is solved yet
    (`RobotKnowledge.rebuild_policy` does).
    """
    c = settings.common
    office = load_map(c.map_path)
    if settings.br is not None:
        office = office.with_blocking_rate(settings.br)
    kb = KnowledgeBase.load(office, c.kb_paths, c.state_dir)
    knowledge = RobotKnowledge(office, kb, channel_of(settings.input), streams.policy,
                               settings.dialog)
    if not settings.learn:
        return knowledge, None, None
    # Both learners draw from the learner stream in turn: the first practice ends before
    # idle learning starts.
    chunk = settings.learn_chunk or LEARN_CHUNK
    learning = IdleLearning(IdleLearner(kb, streams.learner, LearnConfig(episodes=chunk)),
                            settings.learn_budget)
    first = IdleLearner(kb, streams.learner, LearnConfig(episodes=FIRST_EPISODES))
    return knowledge, learning, first


def _script_lines(settings: RunSettings) -> LineSource:
    assert settings.script is not None
    try:
        text = settings.script.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise BadInputError(f"--script {settings.script}: cannot read ({exc})") from None
    return LineSource(io.StringIO(text))  # read like a person typing, as fast as it goes


def _recorded(settings: RunSettings, knowledge: RobotKnowledge, console: Console,
              rng: np.random.Generator, recognizer: Recognizer
              ) -> tuple[RecordingListener, Openings, str]:
    """The headless recorded-audio person (drawing from `rng`) and the recogniser hearing it."""
    assert settings.audio_dir is not None
    vocab = knowledge.kb.vocabulary
    recordings = RecordingSet.load(settings.audio_dir, vocab)
    listener = RecordingListener(recordings, AudioFrontend(recognizer), console, rng)
    model = knowledge.policy.model  # the requests and prior the dialog was just solved on
    requests = [tuple(r) for r in model.requests]
    prior = np.asarray(model.prior, dtype=np.float64)
    if settings.truth is not None and settings.truth not in requests:
        raise BadInputError(f"--truth {','.join(settings.truth)}: not a request the knowledge "
                            f"base knows (items {', '.join(vocab.items)}; rooms "
                            f"{', '.join(vocab.rooms)}; persons {', '.join(vocab.persons)})")
    # A folder may hold a sample of the requests (speech-eval --make-recordings --requests):
    # the simulated person only wants requests it can say.
    have = recordings.recorded_requests()  # once: has_request per request scans every file
    recorded = np.array([r in have for r in requests])
    if settings.truth is not None and not recorded[requests.index(settings.truth)]:
        raise BadInputError(f"--truth {','.join(settings.truth)}: {settings.audio_dir} has no "
                            "recording of that request")
    if not recorded.any():
        raise BadInputError(f"{settings.audio_dir}: no request sentence recordings")
    if not recorded.all():
        prior = prior * recorded / float((prior * recorded).sum())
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


def _microphone(settings: RunSettings, knowledge: RobotKnowledge, console: Console
                ) -> tuple[Any, Recognizer] | None:
    """The microphone and its recogniser, or None (said in one line) to carry on in text.

    Raises:
        BadInputError: ``--mic-device`` names no input device.
    """
    try:
        recognizer = make_recognizer(settings.asr.value, knowledge.kb.vocabulary,
                                     settings.vosk_model)
        from speech.sounddevice_backend import MicrophoneSource  # the mic extra

        return MicrophoneSource(settings.mic_device), recognizer
    except ImportError as exc:
        console.warn(f"microphone unavailable ({exc}); install the mic extra; carrying on in text")
    except BackendUnavailableError as exc:
        console.warn(f"{exc}; carrying on in text")
    return None


def check_devices(settings: RunSettings) -> None:
    """Fail at once, before the knowledge is loaded, on a device name that fits no device.

    Raises:
        BadInputError: ``--mic-device`` or ``--speaker-device`` names no such device.
    """
    wanted = [(settings.mic_device, "input"), (settings.speaker_device, "output")]
    if all(spec is None for spec, _ in wanted):
        return
    try:
        from speech.sounddevice_backend import find_device
    except ImportError:  # said later, in one line, where the device is opened
        return
    for spec, kind in wanted:
        if spec is not None:
            with contextlib.suppress(BackendUnavailableError):  # no device at all: said later
                find_device(spec, kind)  # type: ignore[arg-type]


async def run_runtime(settings: RunSettings, stdin: TextIO) -> int:
    """Run `krr-assistant run` to its end and return the exit code."""
    console = Console(settings.common.json)
    check_devices(settings)
    zenoh = bus_config(settings)  # a bad option is said before the knowledge base loads
    streams = Streams.from_seed(settings.common.seed)
    console.info("loading the knowledge base and solving the dialog policy")
    knowledge, learning, first = await asyncio.to_thread(load_knowledge, settings, streams)
    lines: LineSource | None = None
    openings: Openings | None = None
    listener: Listener
    say: Callable[[str], object]
    mic = _microphone(settings, knowledge, console) if settings.input is InputMode.MIC else None
    if settings.input is InputMode.MIC and mic is None:
        knowledge.params = channel_of(InputMode.TEXT)  # typed fallback, before the first solve
    calibration = channel_text(InputMode.TEXT if mic is None else settings.input)
    heard_by = (make_recognizer(settings.asr.value, knowledge.kb.vocabulary, settings.vosk_model)
                if settings.input is InputMode.AUDIO else mic[1] if mic is not None else None)
    if heard_by is not None:  # the speech channel: measured (calibration) or assumed
        knowledge.params, calibration = speech_channel(settings.calibration, heard_by.name,
                                                       knowledge.kb.vocabulary)
    await asyncio.to_thread(knowledge.rebuild_policy)
    if settings.input is InputMode.AUDIO:
        assert heard_by is not None
        listener, openings, asr = _recorded(settings, knowledge, console, streams.listener,
                                            heard_by)
        voice = Voice.create(settings.tts, console, settings.out_dir)
        say = voice.say
    elif mic is not None:
        blocks, recognizer = mic
        voice = Voice.create(settings.tts, console, None, settings.speaker_device)
        # started only once the microphone is gone
        typed = LineSource(stdin, on_line=console.line_entered)
        played = getattr(voice.player, "reference", None)
        live = LiveListener(blocks, recognizer, console, on_speech_start=voice.interrupt,
                            fallback=TextListener(typed, knowledge.text, console),
                            gate=EchoGate(played) if settings.echo_gate and played is not None
                            else None)
        listener, openings, asr = live, live.opening, recognizer.name
        say = voice.say_background
    else:
        script = settings.input is InputMode.SCRIPT
        lines = (_script_lines(settings) if script
                 else LineSource(stdin, on_line=console.line_entered))
        lines.start()
        listener = TextListener(lines, knowledge.text, console, echo=script)
        asr = "text"
        voice = Voice.create(Tts.NONE if script else settings.tts, console, None,
                             settings.speaker_device)
        say = voice.say
    kb = knowledge.kb
    console.info(f"map {knowledge.office.name}, knowledge base v{kb.version}, "
                 f"{len(kb.requests())} requests; speech in: {asr}, calibration: "
                 f"{calibration}; voice: {voice.description}", kb_version=kb.version,
                 asr=asr, calibration=calibration, channel=dataclasses.asdict(knowledge.params))
    try:
        async with await ZenohTransport.open(zenoh) as bus:
            runtime = Runtime(settings, bus, knowledge, streams, console, lines, listener,
                              say=say, openings=openings, learning=learning,
                              first_practice=first)
            return await runtime.run()
    finally:
        voice.close()
        if mic is not None:
            mic[0].close()


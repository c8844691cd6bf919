"""Builds the runtime from its settings, then runs it.

Console, knowledge, learning, bus, listener and voice are made here, each random part with its
own stream of the one `SeedSequence` of `run` (`assistant.seeds.Streams`).
"""

from __future__ import annotations

import asyncio
import io
from collections.abc import Awaitable, Callable
from typing import TextIO

import numpy as np

from assistant.runtime.app import Runtime
from assistant.runtime.console import Console, LineSource
from assistant.runtime.knowledge import RobotKnowledge
from assistant.runtime.learning import FIRST_EPISODES, LEARN_CHUNK, IdleLearning
from assistant.runtime.listeners import LiveListener, RecordingListener, TextListener
from assistant.runtime.session import Listener
from assistant.runtime.settings import InputMode, RunSettings, Tts
from assistant.runtime.voice import Voice
from assistant.runtime.wiring import channel_of
from assistant.seeds import Streams
from bus.config import ZenohConfig
from bus.errors import BackendUnavailableError, BadInputError
from bus.zenoh_transport import ZenohTransport
from reasoning.kb import KnowledgeBase
from reasoning.learning import IdleLearner, LearnConfig
from sim_world.office_map import load_map
from speech.backends import make_recognizer
from speech.frontend import AudioFrontend
from speech.live import MicrophoneSource
from speech.protocols import Recognition, Recognizer
from speech.recordings import RecordingSet

Openings = Callable[[], Awaitable[Recognition | None]]


def bus_config(settings: RunSettings) -> ZenohConfig:
    """The runtime's zenoh settings: the user's file, ``--connect`` endpoints or the 7447 hub."""
    if settings.zenoh_config is not None:
        return ZenohConfig.from_file(settings.zenoh_config, settings.connect)
    if settings.connect:
        return ZenohConfig.from_options(None, settings.connect, client=settings.client)
    return ZenohConfig.loopback(settings.bus_port)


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
    knowledge = RobotKnowledge(office, kb, channel_of(settings.input), streams.policy)
    if not settings.learn:
        return knowledge, None, None
    # Both learners draw from the learner stream in turn: the first practice ends before
    # idle learning starts.
    learning = IdleLearning(IdleLearner(kb, streams.learner, LearnConfig(episodes=LEARN_CHUNK)),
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
              rng: np.random.Generator) -> tuple[RecordingListener, Openings, str]:
    """The headless recorded-audio person (drawing from `rng`) and the recogniser hearing it."""
    assert settings.audio_dir is not None
    vocab = knowledge.kb.vocabulary
    recordings = RecordingSet.load(settings.audio_dir, vocab)
    recognizer = make_recognizer(settings.asr.value, vocab, settings.vosk_model)
    listener = RecordingListener(recordings, AudioFrontend(recognizer), console, rng)
    requests = [tuple(r) if isinstance(r, tuple) else (r.item, r.room, r.person)
                for r in knowledge.kb.requests()]
    prior = knowledge.kb.request_prior()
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


def _microphone(settings: RunSettings, knowledge: RobotKnowledge, console: Console
                ) -> tuple[MicrophoneSource, Recognizer] | None:
    """The microphone and its recogniser, or None (said in one line) to carry on in text."""
    try:
        recognizer = make_recognizer(settings.asr.value, knowledge.kb.vocabulary,
                                     settings.vosk_model)
        return MicrophoneSource(), recognizer
    except BackendUnavailableError as exc:
        console.warn(f"{exc}; carrying on in text")
        return None


async def run_runtime(settings: RunSettings, stdin: TextIO) -> int:
    """Run `krr-assistant run` to its end and return the exit code."""
    console = Console(settings.common.json)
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
    await asyncio.to_thread(knowledge.rebuild_policy)
    if settings.input is InputMode.AUDIO:
        listener, openings, asr = _recorded(settings, knowledge, console, streams.listener)
        voice = Voice.create(settings.tts, console, settings.out_dir)
        say = voice.say
    elif mic is not None:
        blocks, recognizer = mic
        voice = Voice.create(settings.tts, console, None)
        live = LiveListener(blocks, recognizer, console, on_speech_start=voice.interrupt)
        listener, openings, asr = live, live.opening, recognizer.name
        say = voice.say_background
    else:
        script = settings.input is InputMode.SCRIPT
        lines = _script_lines(settings) if script else LineSource(stdin)
        lines.start()
        listener = TextListener(lines, knowledge.text, console, echo=script)
        asr = "text"
        voice = Voice.create(Tts.NONE if script else settings.tts, console, None)
        say = voice.say
    kb = knowledge.kb
    console.info(f"map {knowledge.office.name}, knowledge base v{kb.version}, "
                 f"{len(kb.requests())} requests; speech in: {asr}; "
                 f"voice: {voice.description}", kb_version=kb.version)
    try:
        async with await ZenohTransport.open(bus_config(settings)) as bus:
            runtime = Runtime(settings, bus, knowledge, streams, console, lines, listener,
                              say=say, openings=openings, learning=learning,
                              first_practice=first)
            return await runtime.run()
    finally:
        voice.close()

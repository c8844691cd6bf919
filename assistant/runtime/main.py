"""Builds the runtime from its settings: console, brain, bus, listener, voice; then runs it."""

from __future__ import annotations

import asyncio
from typing import TextIO

from assistant.runtime.app import Runtime
from assistant.runtime.console import Console, LineSource, ScriptSource
from assistant.runtime.listeners import TextListener
from assistant.runtime.settings import RunSettings
from assistant.runtime.wiring import Brain
from bus.config import ZenohConfig
from bus.errors import BadInputError
from bus.zenoh_transport import ZenohTransport


def bus_config(settings: RunSettings) -> ZenohConfig:
    """The runtime's zenoh settings: the user's file, or the loopback hub on `bus_port`."""
    if settings.zenoh_config is not None:
        return ZenohConfig.from_file(settings.zenoh_config)
    return ZenohConfig.loopback(settings.bus_port)


async def run_runtime(settings: RunSettings, stdin: TextIO) -> int:
    """Run `krr-assistant run` to its end and return the exit code."""
    console = Console(settings.common.json)
    console.info("loading the knowledge base and solving the dialog policy")
    brain = await asyncio.to_thread(Brain.load, settings)
    console.info(f"map {brain.office.name}, knowledge base v{brain.kb.version}, "
                 f"{len(brain.kb.requests())} requests; speech: text; voice: none")
    lines: LineSource
    if settings.input == "script":
        assert settings.script is not None
        try:
            text = settings.script.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise BadInputError(f"--script {settings.script}: cannot read ({exc})") from None
        lines = ScriptSource(text.splitlines())
    elif settings.input == "text":
        lines = LineSource(stdin)
    else:
        raise BadInputError(f"input mode {settings.input!r} is not available in this build")
    lines.start()
    listener = TextListener(lines, brain.text, console, echo=settings.input == "script")
    async with await ZenohTransport.open(bus_config(settings)) as bus:
        runtime = Runtime(settings, bus, brain, console, lines, listener, say=lambda _t: None)
        return await runtime.run()

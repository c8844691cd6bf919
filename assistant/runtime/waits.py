"""What the runtime's main loop waits on between deliveries, and what wakes it."""

from __future__ import annotations

import asyncio
import enum
from collections.abc import Awaitable
from dataclasses import dataclass

from speech.protocols import Recognition


class Source(enum.Enum):
    """Where a delivery request came from."""

    BUS = "bus"
    """A `DeliveryRequest` on the ``request`` key."""
    AUDIO = "audio"
    """The person speaking (recordings or the microphone)."""
    CONSOLE = "console"
    """A typed or scripted line."""


@dataclass(frozen=True, slots=True)
class Incoming:
    """A delivery request waiting to be served: its opening recognition and where it came from."""

    recognition: Recognition
    source: Source


@dataclass(frozen=True, slots=True)
class Heard:
    """What the person said or typed while the robot waited for a request (None: input ended)."""

    said: Recognition | str | None
    source: Source


class Stopped(enum.Enum):
    """The stop event was set while the robot waited for a request."""

    STOPPED = "stopped"


Waited = Incoming | Heard | Stopped
"""What the main loop can be woken by between deliveries."""


async def tagged(said: Awaitable[Recognition | str | None], source: Source) -> Heard:
    """What `said` gives, marked with where it came from."""
    return Heard(await said, source)


async def stopped(stop: asyncio.Event) -> Stopped:
    """`Stopped.STOPPED` once `stop` is set."""
    await stop.wait()
    return Stopped.STOPPED

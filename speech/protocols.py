"""What speech gives the dialog manager: typed observations, and the Recognizer/Synthesizer shapes.

The dialog manager never sees audio or raw text. It tells the recogniser what it just asked (an
`Expectation`), and gets back a `Recognition` whose `observation` is one of:

* `VALUES`: slot values heard, e.g. ``{"item": "coke"}`` after "Which item is it?", or up to all
  three slots after the opening request ("a coke for bob to office two") or after a general
  question answered with the whole request;
* `YES` / `NO`: the answer to a confirming question;
* `UNKNOWN`: nothing usable was heard (speech outside the grammar, silence, noise). This is an
  explicit observation, never a made-up value.

Values are the knowledge base's symbols (``coke``, ``room2``, ``bob``), never spoken forms.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

#: The three slots of a delivery request, in the order the dialog uses them.
SLOTS: tuple[str, ...] = ("item", "room", "person")


class PromptKind(enum.Enum):
    """The kinds of thing the robot can have just asked."""

    REQUEST = "request"
    """The opening "How can I help you?": any request sentence form."""
    ASK_SLOT = "ask_slot"
    """A general question about one slot ("Which item is it?")."""
    CONFIRM = "confirm"
    """A confirming question about one value ("Should I deliver a coke?"): yes or no."""


@dataclass(frozen=True, slots=True)
class Expectation:
    """What the robot just asked; each recogniser compiles its grammar from it."""

    kind: PromptKind
    slot: str | None = None
    """The slot asked about (ASK_SLOT, CONFIRM); one of `SLOTS`."""
    value: str | None = None
    """The value being confirmed (CONFIRM only), a knowledge-base symbol."""


@dataclass(frozen=True, slots=True)
class Vocabulary:
    """The knowledge base's sorts that grammars are built from (so a new person needs no code)."""

    items: tuple[str, ...]
    rooms: tuple[str, ...]
    persons: tuple[str, ...]

    def values(self, slot: str) -> tuple[str, ...]:
        """The symbols of one slot."""
        return {"item": self.items, "room": self.rooms, "person": self.persons}[slot]


class ObservationKind(enum.Enum):
    """What a recognition amounts to for the dialog POMDP."""

    VALUES = "values"
    YES = "yes"
    NO = "no"
    UNKNOWN = "unknown"


@dataclass(frozen=True, slots=True)
class Observation:
    """One dialog observation (see the module docstring)."""

    kind: ObservationKind
    slots: Mapping[str, str] = field(default_factory=lambda: MappingProxyType({}))
    """Slot -> heard value (VALUES only)."""
    confidence: float = 1.0
    """The recogniser's confidence in [0, 1]; the observation model may use it."""

    @staticmethod
    def unknown() -> Observation:
        """The explicit "nothing usable was heard" observation."""
        return Observation(ObservationKind.UNKNOWN, MappingProxyType({}), 0.0)


@dataclass(frozen=True, slots=True)
class Recognition:
    """A recogniser's result: the observation plus what the logs and the bus want to know."""

    observation: Observation
    text: str
    """Raw hypothesis text ("" when nothing was decoded)."""
    backend: str
    """"pocketsphinx", "vosk" or "text"."""
    audio_s: float = 0.0
    """Duration of the audio decoded, in seconds (0 for text)."""
    decode_s: float = 0.0
    """Wall time spent decoding, in seconds."""
    latency_s: float = 0.0
    """From the end of speech to this result, in seconds (VAD hangover included)."""
    error: str | None = None
    """One-line reason when the turn's input was unusable (bad audio); observation is UNKNOWN."""
    snr_db: float | None = None
    """The decoded audio's speech level over its noise floor (`speech.vad.level_snr_db`), where
    the back end measured it."""


@dataclass(frozen=True, slots=True)
class Audio:
    """Mono 16-bit PCM at a known rate; recognisers convert nothing else."""

    samples: npt.NDArray[np.int16]
    sample_rate: int


@runtime_checkable
class Recognizer(Protocol):
    """Turns one utterance (audio or text) into a typed recognition for a given expectation."""

    name: str

    def recognize(self, utterance: Audio | str, expect: Expectation) -> Recognition:
        """Recognise one utterance under the grammar of `expect`; bad input gives UNKNOWN."""
        ...


@runtime_checkable
class Synthesizer(Protocol):
    """Speaks text, or writes it to a WAV file, one utterance at a time."""

    name: str

    def speak(self, text: str) -> None:
        """Speak aloud and return when done (blocking; callers run it off the event loop)."""
        ...

    def to_file(self, text: str, path: str) -> None:
        """Write the spoken text to a WAV file."""
        ...

"""The project's one small exception hierarchy: bugs raise Python's own errors, bad input these.

Expected failures (a misheard answer, a blocked corridor) are data, not exceptions; see the result
types in each package. These exceptions are for input a person or a peer got wrong, and each
message is one line that names the problem, because the command line prints it as it is.
"""

from __future__ import annotations


class KrrError(Exception):
    """Base of every error this project raises on purpose."""


class BadInputError(KrrError):
    """Input from a file, a person or the bus was malformed (exit code 2 at the command line)."""


class MapError(BadInputError):
    """A map file is malformed: unknown keys, rooms outside the grid, unreachable goals."""


class KnowledgeError(BadInputError):
    """A knowledge file (P-log program or learned state) is malformed or inconsistent."""


class AudioError(BadInputError):
    """Audio is unreadable, empty or in a format that cannot be converted."""


class PayloadError(BadInputError):
    """A bus payload is not valid JSON or does not match its schema."""


class ConfigError(BadInputError):
    """A setting or a configuration file (zenoh config, model path) is unusable."""


class BackendUnavailableError(KrrError):
    """An optional backend (vosk model, espeak-ng, audio device, simulator) is not available."""


class DeviceLostError(BackendUnavailableError):
    """A sound device stopped working while in use (unplugged, its sound server gone)."""

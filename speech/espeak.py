"""The espeak-ng command line, run in one place for the recordings and the pronunciations."""

from __future__ import annotations

import shutil
import subprocess

from bus.errors import BackendUnavailableError


def espeak(args: list[str], what: str, timeout: float) -> str:
    """Run ``espeak-ng ARGS`` and return its standard output (text).

    Raises:
        BackendUnavailableError: espeak-ng is not installed, or fails on `what` (named).
    """
    exe = shutil.which("espeak-ng")
    if exe is None:
        raise BackendUnavailableError("espeak-ng is not installed (apt-get install espeak-ng)")
    try:
        done = subprocess.run([exe, *args], check=True, capture_output=True, text=True,
                              timeout=timeout)
    except (subprocess.CalledProcessError, subprocess.TimeoutExpired) as exc:
        raise BackendUnavailableError(f"espeak-ng failed on {what}: {exc}") from None
    return done.stdout

"""The simulator as a child process of the runtime: started, watched and always stopped."""

from __future__ import annotations

import asyncio
import contextlib
import ctypes
import ctypes.util
import signal
import sys
from collections.abc import Sequence

from bus.errors import BackendUnavailableError

PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:
    """In the child, before exec: ask Linux to SIGTERM it when the runtime dies (even by SIGKILL).

    Without it a killed runtime leaves its simulator stepping on its own forever.
    """
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):  # not Linux: the runtime's own shutdown path still holds
        pass


class SimulatorProcess:
    """`krr-assistant sim ...` run as a child; `stop()` ends it within about a second.

    The child gets its own process group, so Ctrl-C in the terminal reaches the runtime only
    and the runtime decides the order of shutdown (the simulator last, so its final messages
    are not lost). Its stdout is discarded; stderr is inherited so its one-line errors show.
    """

    def __init__(self, argv: Sequence[str]) -> None:
        self.argv = [sys.executable, "-m", "assistant.cli", "sim", *argv]
        self._proc: asyncio.subprocess.Process | None = None

    @property
    def pid(self) -> int | None:
        """The child's process id while it runs."""
        return self._proc.pid if self._proc is not None else None

    @property
    def running(self) -> bool:
        """True while the child has not exited."""
        return self._proc is not None and self._proc.returncode is None

    async def start(self) -> None:
        """Start the child (returns at once; wait for its liveliness token to know it is up)."""
        try:
            self._proc = await asyncio.create_subprocess_exec(
                *self.argv,
                stdin=asyncio.subprocess.DEVNULL,
                stdout=asyncio.subprocess.DEVNULL,
                start_new_session=True,
                preexec_fn=_die_with_parent,
            )
        except OSError as exc:
            raise BackendUnavailableError(f"cannot start the simulator: {exc}") from exc

    async def wait(self) -> int:
        """Wait for the child to exit and return its exit code."""
        if self._proc is None:
            return 0
        return await self._proc.wait()

    def kill(self) -> None:
        """Kill the child at once (used by fault tests: the simulator dies mid-delivery)."""
        if self.running and self._proc is not None:
            with contextlib.suppress(ProcessLookupError):
                self._proc.kill()

    async def stop(self, grace_s: float = 0.8) -> int | None:
        """SIGINT, then SIGKILL after `grace_s` seconds; returns the exit code."""
        proc = self._proc
        if proc is None:
            return None
        if proc.returncode is None:
            with contextlib.suppress(ProcessLookupError):
                proc.send_signal(signal.SIGINT)
            try:
                await asyncio.wait_for(proc.wait(), grace_s)
            except TimeoutError:
                with contextlib.suppress(ProcessLookupError):
                    proc.kill()
                await proc.wait()
        return proc.returncode

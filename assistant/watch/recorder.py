"""`--record FILE.mcap` on `run` and `sim`: a `monitor --record` child process beside them.

The recorder is its own process, so recording never takes the simulator's or the runtime's
time: it is started first, joins the same bus the same way, and is waited for until its
subscription is declared (its ready line), so it sees the run from the first sample. When the
run ends it gets SIGTERM and closes the file (summary and footer), and it dies with its parent
like the simulator child does.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

from assistant.runtime.simproc import _die_with_parent
from bus.errors import BackendUnavailableError

READY_S = 60.0
"""Seconds to wait for the recorder's ready line."""


class RecorderProcess:
    """A `krr-assistant monitor --record FILE` child (use as a context manager)."""

    @staticmethod
    def bus_args(zenoh_config: str | Path | None, connect: Sequence[str], client: bool,
                 bus_port: int | None = None) -> list[str]:
        """The recorder's bus options, joining the bus the way its parent does."""
        args = [] if zenoh_config is None else ["--zenoh-config", str(zenoh_config)]
        for endpoint in connect:
            args += ["--connect", endpoint]
        if client and zenoh_config is None:
            args.append("--client")
        if zenoh_config is None and not connect and bus_port is not None:
            args += ["--bus-port", str(bus_port)]
        return args

    def __init__(self, path: Path, robot: str, bus_args: Sequence[str]) -> None:
        self.path = path
        self.argv = [sys.executable, "-m", "assistant.cli", "monitor", "--record", str(path),
                     "--robot", robot, "--json", *bus_args]
        self.proc: subprocess.Popen[str] | None = None
        self.stopped: dict[str, object] = {}
        """The recorder's closing line (samples, counts, dropped) once it has stopped."""

    def __enter__(self) -> RecorderProcess:
        self.proc = subprocess.Popen(self.argv, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True,
                                     preexec_fn=_die_with_parent)
        assert self.proc.stdout is not None  # PIPE was asked for
        line = self.proc.stdout.readline()
        if not line.startswith("{"):
            err = self.proc.stderr.read() if self.proc.stderr else ""
            self.proc.wait()
            last = (err.strip().splitlines() or ["it exited"])[-1]
            raise BackendUnavailableError(f"the recorder did not start: {last}")
        return self

    def __exit__(self, *exc: object) -> None:
        proc, self.proc = self.proc, None
        if proc is None:
            return
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
        try:
            out, _err = proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, _err = proc.communicate()
        for line in out.splitlines():
            if line.startswith("{"):
                doc = json.loads(line)
                if doc.get("event") == "stopped":
                    self.stopped = doc

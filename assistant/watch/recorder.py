"""`--record FILE.mcap` and `--record-ros2 DIR` on `run` and `sim`: a `monitor` child beside them.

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
from bus.errors import BackendUnavailableError, BadInputError

READY_S = 60.0
"""Seconds to wait for the recorder's ready line."""


class RecorderProcess:
    """A `krr-assistant monitor --record FILE --record-ros2 DIR` child (a context manager).

    Either recording may be left out (None), not both.
    """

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

    @staticmethod
    def ros2_args(ros_domain: int | None, ros2_keys: str | None) -> list[str]:
        """The recorder's ROS 2 options (none given: its ``ROS_DOMAIN_ID`` and rmw_zenoh keys)."""
        args = [] if ros_domain is None else ["--ros-domain", str(ros_domain)]
        return args + ([] if ros2_keys is None else ["--ros2-keys", ros2_keys])

    def __init__(self, path: Path | None, robot: str, bus_args: Sequence[str],
                 ros2_bag: Path | None = None, ros2_args: Sequence[str] = ()) -> None:
        if ros2_bag is not None and ros2_bag.exists():
            raise BadInputError(f"--record-ros2 {ros2_bag}: exists; a rosbag2 is a new folder, "
                                "give a path that does not exist yet")
        self.path = path
        self.ros2_bag = ros2_bag
        record = [] if path is None else ["--record", str(path)]
        bag = [] if ros2_bag is None else ["--record-ros2", str(ros2_bag), *ros2_args]
        self.argv = [sys.executable, "-m", "assistant.cli", "monitor", *record, *bag,
                     "--robot", robot, "--json", *bus_args]
        self.proc: subprocess.Popen[str] | None = None
        self.stopped: dict[str, object] = {}
        """The recorder's closing line (samples, counts, dropped; ``ros2``: the bag's) once it
        has stopped."""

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

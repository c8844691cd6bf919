"""Echo cancellation by the sound server: PulseAudio's (or PipeWire's) module-echo-cancel.

The only user of `pactl`. `enable()` loads ``module-echo-cancel`` with the WebRTC canceller over
the current default source (the microphone) and sink (the loudspeaker), or over the ones named,
and makes its two devices the defaults, so `run --mic` (PortAudio's default device, through
ALSA's PulseAudio plugin) records the cancelled microphone and plays through the sink whose
sound the canceller subtracts. Loading it again finds the loaded one. The WebRTC gain control
is off: it lowered a person's speech by 18 dB in our room; noise suppression stays on.
`disable()` unloads it (the server moves streams back to the masters).

Failures are data: `EchoCancel.error` says in one line why it is off (no pactl, no sound
server, the module refused).
"""

from __future__ import annotations

import shutil
import subprocess
from dataclasses import dataclass

SOURCE = "krr_echo_cancel_mic"
SINK = "krr_echo_cancel_speaker"
AEC_ARGS = "analog_gain_control=0 digital_gain_control=0"


@dataclass(frozen=True, slots=True)
class EchoCancel:
    """The sound server's echo canceller as set up (or why it is not)."""

    source: str = SOURCE
    sink: str = SINK
    source_master: str = ""
    """The microphone it cancels."""
    sink_master: str = ""
    """The loudspeaker whose sound it subtracts."""
    module: int | None = None
    """The server's module index (None: not loaded)."""
    error: str | None = None

    @property
    def on(self) -> bool:
        """Whether the canceller is loaded."""
        return self.module is not None and self.error is None


def _pactl(*args: str, env: dict[str, str] | None = None) -> str:
    out = subprocess.run(["pactl", *args], capture_output=True, text=True, timeout=20,
                         env=env)
    if out.returncode != 0:
        raise RuntimeError(" ".join((out.stderr or out.stdout).split()) or
                           f"pactl {args[0]} failed")
    return out.stdout.strip()


def _loaded(env: dict[str, str] | None) -> tuple[int, dict[str, str]] | None:
    """Our canceller's module index and arguments, if it is loaded."""
    for line in _pactl("list", "short", "modules", env=env).splitlines():
        cols = line.split("\t")
        if len(cols) >= 3 and cols[1] == "module-echo-cancel" and SOURCE in cols[2]:
            words = (w.split("=", 1) for w in cols[2].split() if "=" in w)
            return int(cols[0]), {k: v for k, v in words}
    return None


def enable(source: str | None = None, sink: str | None = None,
           env: dict[str, str] | None = None) -> EchoCancel:
    """Load the canceller over `source` and `sink` (None: the defaults) and make it the default.

    Args:
        source: The microphone's PulseAudio source name.
        sink: The loudspeaker's PulseAudio sink name.
        env: The environment `pactl` runs in (None: this process's): names the sound server.
    """
    if shutil.which("pactl") is None:
        return EchoCancel(error="pactl is missing (apt-get install pulseaudio-utils)")
    try:
        loaded = _loaded(env)
        if loaded is None:
            master_in = source or _pactl("get-default-source", env=env)
            master_out = sink or _pactl("get-default-sink", env=env)
            module = int(_pactl(
                "load-module", "module-echo-cancel", "aec_method=webrtc",
                f"source_master={master_in}", f"sink_master={master_out}",
                f"source_name={SOURCE}", f"sink_name={SINK}", "use_master_format=1",
                f'aec_args="{AEC_ARGS}"', env=env))
        else:
            module, margs = loaded
            master_in = margs.get("source_master", "")
            master_out = margs.get("sink_master", "")
        _pactl("set-default-source", SOURCE, env=env)
        _pactl("set-default-sink", SINK, env=env)
    except (RuntimeError, OSError, subprocess.SubprocessError, ValueError) as exc:
        return EchoCancel(error=f"echo cancellation unavailable ({exc})")
    return EchoCancel(source_master=master_in, sink_master=master_out, module=module)


def disable(env: dict[str, str] | None = None) -> EchoCancel:
    """Unload the canceller if it is loaded (the result says it is off)."""
    if shutil.which("pactl") is None:
        return EchoCancel(error="pactl is missing (apt-get install pulseaudio-utils)")
    try:
        loaded = _loaded(env)
        if loaded is not None:
            _pactl("unload-module", str(loaded[0]), env=env)
    except (RuntimeError, OSError, subprocess.SubprocessError) as exc:
        return EchoCancel(error=f"cannot reach the sound server ({exc})")
    return EchoCancel()

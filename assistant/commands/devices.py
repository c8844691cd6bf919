"""`krr-assistant devices`: the sound devices `run --mic` can listen on and speak through."""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict
from typing import Any

from assistant.settings import add_common_options
from speech import pulse_echo_cancel


def add_parser(sub: Any) -> None:
    """Register `devices` on the top-level sub-parsers."""
    p = sub.add_parser(
        "devices", help="list the input and output sound devices (for --mic-device, "
        "--speaker-device)",
        description="List the sound devices PortAudio sees: index, name, host API, channels "
        "and default rate; '*' marks the system default input and output. Give an index or a "
        "(unique part of a) name to `run --mic-device` or `--speaker-device`. "
        "--echo-cancel puts the sound server's echo canceller (PulseAudio/PipeWire "
        "module-echo-cancel, WebRTC) over the default microphone and loudspeaker and makes it "
        "the default, so `run --mic` does not hear its own voice as loud; --no-echo-cancel "
        "removes it.")
    add_common_options(p)
    p.add_argument("--echo-cancel", action=argparse.BooleanOptionalAction, default=None,
                   help="load (or, with --no-echo-cancel, unload) the echo canceller first")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the devices; 0 even when there are none (that is said in one line).

    1 when --echo-cancel was asked for and the sound server would not load it.
    """
    if args.echo_cancel is not None:
        ec = (pulse_echo_cancel.enable() if args.echo_cancel else pulse_echo_cancel.disable())
        doc = {"event": "echo_cancel", "on": ec.on, "source": ec.source, "sink": ec.sink,
               "source_master": ec.source_master, "sink_master": ec.sink_master,
               "error": ec.error}
        if args.json:
            print(json.dumps(doc))
        elif ec.error is not None:
            print(ec.error)
        elif ec.on:
            print(f"echo cancellation on: microphone {ec.source} (over {ec.source_master}), "
                  f"loudspeaker {ec.sink} (over {ec.sink_master}); they are the defaults now")
        else:
            print("echo cancellation off")
        if ec.error is not None:
            return 1
    from speech.sounddevice_backend import list_devices  # raises BackendUnavailableError

    devices = list_devices()
    if args.json:
        for d in devices:
            print(json.dumps({"event": "device", **asdict(d)}))
        return 0
    if not devices:
        print("no sound devices found (run --mic reads typed input then)")
        return 0
    for title, inputs in (("input devices", True), ("output devices", False)):
        chosen = [d for d in devices if (d.inputs if inputs else d.outputs) > 0]
        print(f"{title}:" + ("" if chosen else " none"))
        for d in chosen:
            default = d.default_input if inputs else d.default_output
            channels = d.inputs if inputs else d.outputs
            print(f" {'*' if default else ' '} {d.index:3d}  {d.name}  ({d.host_api}, "
                  f"{channels} ch, {d.default_rate:.0f} Hz)")
    return 0

"""`krr-assistant devices`: the sound devices `run --mic` can listen on and speak through."""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict
from typing import Any

from assistant.settings import add_common_options


def add_parser(sub: Any) -> None:
    """Register `devices` on the top-level sub-parsers."""
    p = sub.add_parser(
        "devices", help="list the input and output sound devices (for --mic-device, "
        "--speaker-device)",
        description="List the sound devices PortAudio sees: index, name, host API, channels "
        "and default rate; '*' marks the system default input and output. Give an index or a "
        "(unique part of a) name to `run --mic-device` or `--speaker-device`.")
    add_common_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the devices; 0 even when there are none (that is said in one line)."""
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

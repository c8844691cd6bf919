"""`krr-assistant run`: the main job — simulator, navigation, dialog and speech on one bus."""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import sys
from pathlib import Path
from typing import Any

from assistant.runtime.settings import DEFAULT_TOPICS, Asr, NavKind, RunSettings, SimKind, Tts
from assistant.settings import (
    add_bus_options,
    add_common_options,
    add_dialog_option,
    add_ros2_options,
)
from assistant.watch.recorder import RecorderProcess

EPILOG = """\
examples:
  krr-assistant run                          type requests; the robot asks, serves and drives
  krr-assistant run --script requests.txt    scripted lines (requests and answers), no person
  krr-assistant run --audio DIR --truth item=coke,room=room2,person=bob
                                             a headless recorded-audio delivery
  krr-assistant run --mic --sim grid         speak the request and the answers
  krr-assistant run --gui                    watch the robot in the pybullet window
  krr-assistant run --ros2                   drive a ROS 2 robot (/scan, /odom -> /cmd_vel)
  krr-assistant run --ros2 --nav nav2        hand each leg to Nav2's navigate_to_pose
  krr-assistant monitor                      (in another terminal) belief, pose and task live
"""


def add_parser(sub: Any) -> None:
    """Register `run` on the top-level sub-parsers."""
    p = sub.add_parser(
        "run", help="the main job: talk, reason, learn and deliver in the simulated office",
        description="Start the pybullet office (a child process), localisation and navigation, "
        "the dialog manager and speech, joined over zenoh on loopback. Type a delivery request "
        "(\"a coke for bob to office two\"), answer the robot's questions, and watch it drive. "
        "While idle it practises navigation (R-Max) and updates its knowledge base.",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    src = p.add_mutually_exclusive_group()
    src.add_argument("--script", metavar="FILE", help="read input lines from FILE, not stdin")
    src.add_argument("--audio", metavar="DIR", help="headless run on WAV recordings in DIR")
    src.add_argument("--mic", action="store_true", help="speak into the microphone")
    p.add_argument("--mic-device", metavar="DEVICE",
                   help="--mic: the input device, by index or name (`krr-assistant devices`; "
                   "default: the system default)")
    p.add_argument("--echo-gate", action="store_true",
                   help="--mic: judge the microphone against what the robot played, so its own "
                        "voice reaching the microphone is never taken for the person's "
                        "(docs/microphone.md; with a canceller: krr-assistant devices "
                        "--echo-cancel)")
    p.add_argument("--speaker-device", metavar="DEVICE",
                   help="the output device of the robot's voice, by index or name (default: the "
                   "system default)")
    p.add_argument("--truth", metavar="item=I,room=R,person=P",
                   help="the simulated person's request in --audio runs (default: from the prior)")
    p.add_argument("--deliveries", type=int, default=1, metavar="N",
                   help="--audio runs: deliveries the simulated person asks for (default: 1)")
    p.add_argument("--asr", choices=[a.value for a in Asr], default=Asr.AUTO.value,
                   help="recogniser for --audio/--mic (auto: vosk when a model is configured, "
                   "else pocketsphinx's bundled US-English model)")
    p.add_argument("--vosk-model", metavar="DIR", help="a vosk model folder (or VOSK_MODEL_PATH)")
    p.add_argument("--calibration", metavar="FILE",
                   help="the recogniser's measured channel (speech-eval --calibrate) for "
                        "--audio/--mic; 'assumed' for the assumed 70/85 channel (default: the "
                        "shipped calibration of the recogniser, if any)")
    p.add_argument("--tts", choices=[t.value for t in Tts], default=Tts.PYTTSX3.value,
                   help="the robot's voice (pyttsx3 with espeak-ng; none: text only)")
    p.add_argument("--out", metavar="DIR", default="out/run",
                   help="where headless runs write the robot's questions as WAV files")
    p.add_argument("--robot", default="robot1", help="robot id on the bus (default: robot1)")
    p.add_argument("--bus-port", type=int, default=7447, metavar="PORT",
                   help="loopback port of the bus hub (default: 7447)")
    add_bus_options(p, "join the bus at this zenoh endpoint (e.g. a router) instead of the "
                    "loopback hub; the simulator child joins there too (repeatable)")
    p.add_argument("--sim", choices=[k.value for k in SimKind], default=SimKind.BULLET.value,
                   help="where legs are driven: the pybullet world (default) or the fast grid "
                   "simulator in this process (long scripted runs)")
    p.add_argument("--no-sim", action="store_true",
                   help="do not start a simulator; use the one already on the bus")
    p.add_argument("--gui", action="store_true", help="open the pybullet window")
    p.add_argument("--realtime", action="store_true", help="simulate at wall-clock speed")
    p.add_argument("--br", type=float, help="walkers' blocking rate (default: the map's)")
    p.add_argument("--no-learn", action="store_true", help="no idle-time learning")
    p.add_argument("--record", metavar="FILE.mcap",
                   help="record the run to an MCAP file (a `monitor --record` process beside it)")
    p.add_argument("--record-ros2", metavar="DIR",
                   help="record the run's ROS 2 topics to DIR, a new rosbag2 folder for "
                        "`ros2 bag play` (a `monitor --record-ros2` process beside it)")
    p.add_argument("--learn-budget", type=int, default=0, metavar="EPISODES",
                   help="stop idle learning after this many episodes (default: no limit)")
    p.add_argument("--learn-chunk", type=int, default=None, metavar="EPISODES",
                   help="episodes per idle-learning session, each ending in a write-back and "
                        "a re-solve (default: 20)")
    p.add_argument("--leg-timeout", type=float, default=600.0, metavar="S",
                   help="a leg not done in S seconds fails (a Nav2 goal is cancelled; "
                        "default: 600)")
    add_dialog_option(p)
    _add_ros2(p)
    add_common_options(p)
    p.set_defaults(func=run)


def _add_ros2(p: argparse.ArgumentParser) -> None:
    t = DEFAULT_TOPICS
    add_ros2_options(p, what="drive a ROS 2 robot that publishes /scan and /odom and takes "
                     "/cmd_vel (no simulator is started), and publish belief, dialog and task "
                     f"on {t.belief}, {t.dialog}, {t.task}")
    g = p.add_argument_group("ROS 2 robot (with --ros2)")
    g.add_argument("--nav", choices=[k.value for k in NavKind], default=NavKind.OWN.value,
                   help="who drives a leg: own (our EKF and learned policy, default) or nav2 "
                        "(a navigate_to_pose goal per leg; implies --ros2)")
    g.add_argument("--ros2-scan", metavar="TOPIC", help=f"the lidar topic (default: {t.scan})")
    g.add_argument("--ros2-odom", metavar="TOPIC",
                   help=f"the odometry topic (default: {t.odom})")
    g.add_argument("--ros2-cmd-vel", metavar="TOPIC",
                   help=f"the drive command topic (default: {t.cmd_vel})")
    g.add_argument("--ros2-state-prefix", metavar="NAMESPACE",
                   help=f"where belief, dialog and task go (default: {t.state_prefix})")
    g.add_argument("--nav2-action", metavar="NAME",
                   help=f"Nav2's NavigateToPose action (default: {t.nav2_action})")
    g.add_argument("--ros2-command-delay", type=int, metavar="PERIODS",
                   help="control periods a Twist takes to reach the wheels (default: 0, a "
                        "base that drives each command as it arrives)")


def run(args: argparse.Namespace) -> int:
    """Run the runtime until the input ends or Ctrl-C."""
    from assistant.runtime.main import run_runtime

    settings = RunSettings.from_args(args)
    try:
        with contextlib.ExitStack() as stack:
            record, bag = getattr(args, "record", None), getattr(args, "record_ros2", None)
            if record or bag:
                stack.enter_context(RecorderProcess(
                    Path(record) if record else None, settings.robot,
                    RecorderProcess.bus_args(settings.zenoh_config, settings.connect,
                                             settings.client, settings.bus_port),
                    Path(bag) if bag else None,
                    RecorderProcess.ros2_args(getattr(args, "ros_domain", None),
                                              getattr(args, "ros2_keys", None))))
            return asyncio.run(run_runtime(settings, sys.stdin))
    except KeyboardInterrupt:
        print("krr-assistant run: stopped", file=sys.stderr)
        return 130

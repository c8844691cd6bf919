"""Settings of `krr-assistant run`, built once at the entry point."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from assistant.settings import CommonSettings


@dataclass(frozen=True, slots=True)
class RunSettings:
    """Everything the runtime is told at start-up."""

    common: CommonSettings
    input: str = "text"
    """"text" (stdin), "script" (lines from a file), "audio" (recordings), "mic"."""
    script: Path | None = None
    """--script FILE: one line per input, as a person would type them."""
    audio_dir: Path | None = None
    """--audio DIR: WAV recordings named by their text (see speech.recordings)."""
    truth: tuple[str, str, str] | None = None
    """--truth: the simulated person's true request in audio runs (None: drawn from the prior)."""
    deliveries: int = 1
    """Audio runs: how many deliveries the simulated person asks for."""
    asr: str = "auto"
    vosk_model: Path | None = None
    tts: str = "pyttsx3"
    out_dir: Path = Path("out/run")
    """Where headless runs write the robot's spoken questions as WAV files."""
    robot: str = "robot1"
    zenoh_config: Path | None = None
    bus_port: int = 7447
    """Loopback port of the bus hub (the simulator child connects to it)."""
    sim: str = "bullet"
    """"bullet": legs driven in the pybullet world (a child process) over the bus; "grid": legs
    in the fast grid simulator in this process (long scripted runs, dialog-side tests)."""
    spawn_sim: bool = True
    """Start the simulator process (False: connect to one already on the bus)."""
    gui: bool = False
    realtime: bool = False
    br: float | None = None
    """Blocking rate of the walkers (None: the map's)."""
    learn: bool = True
    """Idle-time R-Max learning while no delivery is active."""
    learn_budget: int = 0
    """Episodes of idle learning at most (0: until interrupted)."""
    sim_timeout_s: float = 60.0
    """How long to wait for the simulator to come up."""

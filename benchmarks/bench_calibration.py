"""Measured vs assumed speech channel: questions per delivery and correct deliveries.

The real runtime (`krr-assistant run --audio DIR --deliveries N --sim grid --no-learn`) hears
recordings with pocketsphinx, once with the shipped calibration (`--calibration` left out: the
default, measured by scripts/calibrate.sh on en-us, en-us+f3 and en-gb at 20, 10 and 5 dB
SNR) and once with the assumed 70/85 channel (``--calibration assumed``), on two sets
synthesised here:

* clean: the default voices (en-us, en-us+f3), no noise (what `speech-eval --make-recordings`
  writes);
* noisy, held out: voices the calibration never heard (en-us+m3, en-gb-x-rp, en-us+f4) with
  white noise at `--snr` dB (default 10) drawn from another seed.

Each run serves N requests drawn from the prior (same seed, so the same requests for both
channels), every one named in full by the person's opening sentence; the knowledge is one
state learned by 300 practice episodes. Prints questions per delivery and the share served
right, side by side, and the most questions one delivery took (targets: <= 2 questions on
clean recordings; no fall in correct deliveries on the noisy set).

    .venv/bin/python benchmarks/bench_calibration.py [--deliveries 20] [--snr 10]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

from _loopback import free_port

HELD_OUT_VOICES = "en-us+m3,en-gb-x-rp,en-us+f4"


def cli(*argv: str) -> str:
    ran = subprocess.run([sys.executable, "-m", "assistant.cli", *argv], check=True,
                         capture_output=True, text=True, timeout=1800)
    return ran.stdout


def deliveries(rec: Path, state: Path, n: int, calibration: list[str]
               ) -> tuple[float, int, float, int]:
    """(questions per delivery, most in one, share served right, deliveries) of one run."""
    out = cli("run", "--audio", str(rec), "--deliveries", str(n), "--sim", "grid", "--no-learn",
              "--json", "--tts", "none", "--asr", "pocketsphinx", "--state-dir", str(state),
              "--bus-port", str(free_port()), "--seed", "0", *calibration)
    truth, asked, most, right, done = None, 0, 0, 0, 0
    for raw in out.splitlines():
        try:
            doc = json.loads(raw)
        except ValueError:
            continue
        if doc.get("event") == "truth":
            truth = doc["truth"]
        elif doc.get("event") == "outcome":  # a delivery's end, redelivery included
            done += 1
            asked += int(doc["questions"])
            most = max(most, int(doc["questions"]))
            right += doc["served"] == truth
    return asked / done, most, right / done, done


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--deliveries", type=int, default=20)
    ap.add_argument("--snr", type=float, default=10.0, help="noise of the held-out set (dB)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="krr-bench-cal-") as tmp:
        root = Path(tmp)
        state = root / "state"
        cli("learn", "--episodes", "300", "--state-dir", str(state))
        sets = {"clean": root / "clean", f"noisy held-out ({args.snr:g} dB)": root / "noisy"}
        cli("speech-eval", str(sets["clean"]), "--make-recordings")
        cli("speech-eval", str(root / "noisy"), "--make-recordings", "--voices", HELD_OUT_VOICES,
            "--noise-snr", str(args.snr), "--seed", "1")
        print("| recordings | channel | deliveries | questions per delivery | most in one "
              "| served right |")
        print("|---|---|---|---|---|---|")
        for name, rec in sets.items():
            for channel, extra in (("default calibration", []),
                                   ("assumed 70/85", ["--calibration", "assumed"])):
                q, most, right, n = deliveries(rec, state, args.deliveries, extra)
                print(f"| {name} | {channel} | {n} | {q:.2f} | {most} | {100 * right:.0f} % |",
                      flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""How much noise should lower pocketsphinx's confidence: leave-one-out, weight by weight.

The confidence is the grammar score's sigmoid lowered by `noise_weight` per dB that the
utterance's level over its noise floor falls below `clear_snr_db`
(`speech.pocketsphinx_backend`). For each weight this decodes the shipped calibration's
recordings as scripts/calibrate.sh makes them (en-us, en-us+f3 and en-gb at 20, 10 and 5 dB,
seed 0), counts them into a calibration, and scores the dialog channel it gives every heard
value, that value left out (`bench_calibration_loo.py`, slot bins with the shipped shrink), in
nats per value (lower is better). Beside it, for the fully named requests of the clean
recordings of `speech-eval --make-recordings` (en-us, en-us+f3, no noise): how many fall in
the top confidence bin, and the least and mean chance the channel gives all three heard
slots being right (the product of their accuracies).

    .venv/bin/python benchmarks/bench_noise_weight.py [--weights 0,0.05,0.1,0.15,0.2,0.3]
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from bench_calibration_loo import left_out, log_loss, slot_bins

from assistant.dialog.calibrated import SHRINK, params_from
from speech.calibration import BIN_EDGES, confidence_bin, measure
from speech.evaluation import evaluate, truths
from speech.frontend import AudioFrontend
from speech.pocketsphinx_backend import NOISE_WEIGHT, PocketsphinxRecognizer, PocketsphinxSettings
from speech.protocols import SLOTS, Vocabulary
from speech.recordings import RecordingSet


def make(folder: Path, *extra: str) -> None:
    subprocess.run([sys.executable, "-m", "assistant.cli", "speech-eval", str(folder),
                    "--make-recordings", *extra], check=True, capture_output=True, timeout=900)


def decode(folder: Path, vocabulary: Vocabulary, weight: float) -> list[tuple[Any, Any, Any]]:
    """(expectation, recording, recognition) per file, as `speech-eval` decodes them."""
    recognizer = PocketsphinxRecognizer(vocabulary, PocketsphinxSettings(noise_weight=weight))
    frontend = AudioFrontend(recognizer)
    heard: list[tuple[Any, Any, Any]] = []

    def recognise(path: Path, expect: Any, rec: Any) -> Any:
        result = frontend.recognize(path, expect)
        heard.append((expect, rec, result))
        return result

    evaluate(RecordingSet.load(folder, vocabulary), vocabulary, recognizer.name, recognise)
    return heard


def main() -> int:
    from reasoning.kb import KnowledgeBase
    from sim_world.office_map import load_map

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--weights", default="0,0.05,0.1,0.15,0.2,0.3",
                    help="noise weights to score, comma-separated")
    args = ap.parse_args()
    try:
        weights = [float(w) for w in args.weights.split(",")]
    except ValueError:
        ap.error(f"--weights {args.weights}: expected numbers separated by commas")
    with tempfile.TemporaryDirectory(prefix="krr-bench-noise-") as tmp:
        root = Path(tmp)
        vocabulary = KnowledgeBase.load(load_map(None), [], root / "state").vocabulary
        make(root / "cal", "--voices", "en-us,en-us+f3,en-gb", "--noise-snr", "20,10,5",
             "--seed", "0")
        make(root / "clean")
        print("| noise weight | log-loss per value (nats), left out | values | clean requests "
              "in the top bin | all three right: least, mean |")
        print("|---|---|---|---|---|")
        top = len(BIN_EDGES) - 2
        for w in weights:
            cal = measure("pocketsphinx", vocabulary, truths(decode(root / "cal", vocabulary, w)))
            loss, n = log_loss(left_out(cal), slot_bins(SHRINK))
            clean = [r for _, rec, r in decode(root / "clean", vocabulary, w)
                     if not rec.oov and rec.slots and len(rec.slots) == 3]
            in_top = sum(confidence_bin(r.observation.confidence) == top for r in clean)
            params = params_from(cal)
            joint = [math.prod(params.accuracy_of(s, r.observation.confidence) for s in SLOTS)
                     for r in clean]
            mark = " (shipped)" if w == NOISE_WEIGHT else ""
            print(f"| {w:g}{mark} | {loss:.4f} | {n} | {in_top} of {len(clean)} | "
                  f"{min(joint):.3f}, {sum(joint) / len(joint):.3f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""How much noise should lower pocketsphinx's confidence: leave-one-out, weight by weight.

The confidence is the grammar score's sigmoid lowered by `noise_weight` per dB that the
utterance's level over its noise floor falls below `clear_snr_db`
(`speech.pocketsphinx_backend.noise_lowered`). This decodes the shipped calibration's
recordings once, as scripts/calibrate.sh makes them (en-us, en-us+f3 and en-gb at 20, 10 and
5 dB, seed 0), and re-weights their confidences per weight (the weight changes nothing else).
For each weight it counts them into a calibration and scores the dialog channel it gives every
heard value, that value left out (`bench_calibration_loo.py`, slot bins with the shipped
shrink), in nats per value (lower is better). Beside it, for the fully named requests of the
clean recordings of `speech-eval --make-recordings` (en-us, en-us+f3, no noise): how many fall
in the top confidence bin, and the least and mean chance the channel gives all three slots
being right (the product of their accuracies at the request's confidence; a rejected request
counts at confidence 0).

    .venv/bin/python benchmarks/bench_noise_weight.py [--weights 0,0.05,0.1,0.15,0.2,0.3]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import tempfile
from pathlib import Path
from typing import Any

from bench_calibration import cli
from bench_calibration_loo import left_out, log_loss, slot_bins

from assistant.dialog.calibrated import SHRINK, params_from
from speech.calibration import BIN_EDGES, confidence_bin, measure
from speech.evaluation import evaluate, truths
from speech.frontend import AudioFrontend
from speech.pocketsphinx_backend import (
    NOISE_WEIGHT,
    PocketsphinxRecognizer,
    PocketsphinxSettings,
    noise_lowered,
)
from speech.protocols import SLOTS, ObservationKind, Recognition, Vocabulary
from speech.recordings import RecordingSet

Heard = list[tuple[Any, Any, Recognition]]


def decode(folder: Path, vocabulary: Vocabulary) -> Heard:
    """(expectation, recording, recognition) per file, as `speech-eval` decodes them.

    The confidences are the grammar score's alone (no noise weight).
    """
    recognizer = PocketsphinxRecognizer(vocabulary, PocketsphinxSettings(noise_weight=0.0))
    frontend = AudioFrontend(recognizer)
    heard: Heard = []
    evaluate(RecordingSet.load(folder, vocabulary), vocabulary, recognizer.name,
             lambda path, expect, rec: frontend.recognize(path, expect), keep=heard)
    return heard


def weighted(heard: Heard, weight: float) -> Heard:
    """The same recognitions with the confidence `noise_weight` would have given them: the
    weight enters only the confidence (`noise_lowered`), never the text, the rejection or the
    decoders' state, so one decode serves every weight."""
    settings = PocketsphinxSettings(noise_weight=weight)
    out: Heard = []
    for expect, rec, r in heard:
        c = r.observation.confidence
        if r.observation.kind is not ObservationKind.UNKNOWN and 0.0 < c < 1.0:
            z = math.log(c / (1.0 - c))
            c = noise_lowered(z, r.snr_db if r.snr_db is not None else math.inf, settings)
            r = dataclasses.replace(r, observation=dataclasses.replace(r.observation,
                                                                       confidence=c))
        out.append((expect, rec, r))
    return out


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
    vocabulary = KnowledgeBase.load(load_map(None)).vocabulary
    with tempfile.TemporaryDirectory(prefix="krr-bench-noise-") as tmp:
        root = Path(tmp)
        cli("speech-eval", str(root / "cal"), "--make-recordings", "--voices",
            "en-us,en-us+f3,en-gb", "--noise-snr", "20,10,5", "--seed", "0")
        cli("speech-eval", str(root / "clean"), "--make-recordings")
        cal_heard = decode(root / "cal", vocabulary)
        clean_heard = [h for h in decode(root / "clean", vocabulary)
                       if not h[1].oov and len(h[1].slots) == 3]
    print("| noise weight | log-loss per value (nats), left out | values | clean requests "
          "in the top bin | all three right: least, mean |")
    print("|---|---|---|---|---|")
    top = len(BIN_EDGES) - 2
    for w in weights:
        cal = measure("pocketsphinx", vocabulary, truths(weighted(cal_heard, w)))
        loss, n = log_loss(left_out(cal), slot_bins(SHRINK))
        clean = [r for _, _, r in weighted(clean_heard, w)]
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

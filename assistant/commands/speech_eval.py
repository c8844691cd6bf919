"""`krr-assistant speech-eval DIR`: score a folder of WAVs named by their text (or make one)."""

from __future__ import annotations

import argparse
import json
import math
import tempfile
from pathlib import Path
from typing import Any

from assistant.seeds import Streams
from assistant.settings import CommonSettings, add_common_options
from bus.errors import BadInputError

_HELP_LAYOUT = """\
DIR holds WAV files named by what they say ("a coke for bob to office two.wav", "coke.wav",
"office two.wav", "bob.wav", "yes.wav", "no.wav"), plus "oov_<anything>.wav" files of unrelated
speech; "__<tag>" before ".wav" marks a variant ("yes__anna.wav"). --make-recordings writes such
a folder with espeak-ng from the knowledge base's items, rooms and persons.
"""


def add_parser(sub: Any) -> None:
    """Register `speech-eval` on the top-level sub-parsers."""
    p = sub.add_parser(
        "speech-eval",
        help="score a recogniser on a folder of WAVs named by their text",
        description="Decode every WAV of DIR under the question it answers and report "
        "transcription accuracy, word error rate, slot accuracy, rejection of oov_* files, "
        "real-time factor and end-of-speech-to-result latency.",
        epilog=_HELP_LAYOUT,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("dir", metavar="DIR", help="recordings folder")
    p.add_argument("--asr", choices=("pocketsphinx", "vosk", "text"), default="pocketsphinx",
                   help="recogniser (default: pocketsphinx; text scores the file names)")
    p.add_argument("--vosk-model", metavar="DIR", help="vosk model folder (or VOSK_MODEL_PATH)")
    p.add_argument("--make-recordings", action="store_true",
                   help="write a recordings folder to DIR with espeak-ng, then stop")
    p.add_argument("--voices", default="en-us,en-us+f3",
                   help="espeak-ng voices for --make-recordings (comma-separated)")
    p.add_argument("--speech-rate", type=int, default=150, metavar="WPM",
                   help="speaking rate for --make-recordings (default: 150)")
    p.add_argument("--requests", type=int, default=None, metavar="N",
                   help="request sentences --make-recordings writes at most: a seeded sample "
                   "naming every item, room and person when there are more (default: 300)")
    p.add_argument("--noise-snr", default=None, metavar="DB[,DB...]",
                   help="mix white noise at this SNR into --make-recordings; several "
                        "(20,10,5): one file per SNR, tagged __snr<DB>")
    p.add_argument("--out", metavar="FILE", help="also write the JSON report here")
    p.add_argument("--calibration", metavar="FILE",
                   help="the channel the belief after each opening is computed with "
                        "(belief_top_accuracy): a calibration file or 'assumed' (default: the "
                        "recogniser's shipped calibration where it fits the knowledge base, "
                        "else the assumed channel; --asr text: the typed channel)")
    p.add_argument("--calibrate", metavar="FILE",
                   help="also write the measured channel (per prompt kind and slot: right value, "
                        "other value, yes/no, unknown) to FILE, for run/chat --calibration")
    add_common_options(p)
    p.set_defaults(func=run)


def _knowledge(settings: CommonSettings) -> Any:
    from reasoning.kb import KnowledgeBase
    from sim_world.office_map import load_map

    office = load_map(settings.map_path)
    state = settings.state_dir if settings.state_dir.exists() else Path(tempfile.mkdtemp())
    return KnowledgeBase.load(office, settings.kb_paths, state)


def _belief_channel(calibration: str | None, asr: str, vocabulary: Any) -> tuple[Any, str]:
    """The channel the belief after the opening hears through, and how it is said."""
    from assistant.dialog.pomdp import TYPED, ObservationParams
    from assistant.runtime.wiring import ASSUMED_TEXT, TYPED_TEXT, speech_channel

    if calibration is not None:
        return speech_channel(calibration, asr, vocabulary)
    if asr == "text":
        return TYPED, TYPED_TEXT
    try:
        return speech_channel(None, asr, vocabulary)
    except BadInputError:  # measured on another vocabulary (the building's 50 people)
        return ObservationParams(), (f"{ASSUMED_TEXT}; the shipped calibration is for "
                                     "another vocabulary")


def _opening_scores(kb: Any, heard: list[tuple[Any, Any, Any]], params: Any,
                    channel: str) -> Any:
    """Per slot said in an opening: 1-best and belief-top accuracy (`opening_score`)."""
    from assistant.dialog.opening_score import score_openings
    from assistant.dialog.scaled_model import request_grid
    from speech.protocols import SLOTS, PromptKind

    v = kb.vocabulary
    openings = [(dict(rec.slots), result.observation) for expect, rec, result in heard
                if expect.kind is PromptKind.REQUEST and not rec.oov]
    values = tuple(v.values(s) for s in SLOTS)
    return score_openings(openings, kb.request_prior_factored(), values, request_grid(v),
                          params, channel)


def _write_calibration(path: Path, asr: str, vocabulary: Any, folder: Path,
                       heard: list[tuple[Any, Any, Any]]) -> Any:
    """The channel measured on the folder's in-grammar files (`speech.calibration`)."""
    from speech.calibration import measure
    from speech.evaluation import truths

    made = f"speech-eval {folder.name} --asr {asr}"
    calibration = measure(asr, vocabulary, truths(heard), made=made)
    try:
        calibration.write(path)
    except OSError as exc:
        raise BadInputError(f"--calibrate {path}: cannot write ({exc})") from None
    return calibration


def _confusion_loo(calibration: Any) -> tuple[str, list[dict[str, Any]]]:
    """The confusion strengths' leave-one-out table (`calibrated.confusion_table`)."""
    from assistant.dialog.calibrated import confusion_table
    from assistant.dialog.confusion import format_table

    table, chosen = confusion_table(calibration)
    rows = [{"strength": None if math.isinf(r.strength) else r.strength,
             "log_loss": r.log_loss, "values": r.values, "chosen": r.strength == chosen}
            for r in table]
    return "confusion smoothing, leave-one-out:\n" + format_table(table, chosen), rows


def _snrs(text: str | None) -> tuple[float, ...] | None:
    """--noise-snr's levels (None: clean)."""
    if text is None:
        return None
    try:
        snrs = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise BadInputError(f"--noise-snr {text}: expected dB values separated by commas"
                            ) from None
    if len(set(snrs)) != len(snrs) or not all(math.isfinite(x) for x in snrs):
        raise BadInputError(f"--noise-snr {text}: expected distinct, finite dB values")
    return snrs


def run(args: argparse.Namespace) -> int:
    """Make a recordings folder, or score one."""
    from speech.backends import make_recognizer
    from speech.evaluation import evaluate
    from speech.frontend import AudioFrontend
    from speech.recordings import (
        MAX_REQUESTS,
        RecordingSet,
        sample_requests,
        synthesise_recordings,
    )

    settings = CommonSettings.from_args(args)
    kb = _knowledge(settings)
    vocabulary = kb.vocabulary
    folder = Path(args.dir)
    if args.make_recordings:
        voices = tuple(v.strip() for v in args.voices.split(",") if v.strip())
        if not voices:
            raise BadInputError("--voices needs at least one espeak-ng voice")
        if args.requests is not None and args.requests < 1:
            raise BadInputError(f"--requests must be at least 1, not {args.requests}")
        rng = Streams.from_seed(settings.seed).recordings
        requests = sample_requests(vocabulary, args.requests or MAX_REQUESTS, rng)
        files = synthesise_recordings(folder, vocabulary, voices=voices, rate=args.speech_rate,
                                      noise_snr_db=_snrs(args.noise_snr), rng=rng,
                                      requests=requests)
        if settings.json:
            print(json.dumps({"recordings": str(folder), "files": len(files)}))
        else:
            print(f"wrote {len(files)} recordings to {folder}")
        return 0
    recordings = RecordingSet.load(folder, vocabulary)
    recognizer = make_recognizer(args.asr, vocabulary, args.vosk_model)
    params, channel = _belief_channel(args.calibration, recognizer.name, vocabulary)
    if args.asr == "text":
        def recognise(path: Path, expect: Any, rec: Any) -> Any:
            return recognizer.recognize(rec.text if not rec.oov else path.stem, expect)
    else:
        frontend = AudioFrontend(recognizer)

        def recognise(path: Path, expect: Any, rec: Any) -> Any:
            return frontend.recognize(path, expect)

    heard: list[tuple[Any, Any, Any]] = []
    report = evaluate(recordings, vocabulary, recognizer.name, recognise, keep=heard)
    loo_text, loo_rows = "", list[dict[str, Any]]()
    if args.calibrate:
        measured = _write_calibration(Path(args.calibrate), recognizer.name, vocabulary,
                                      folder, heard)
        loo_text, loo_rows = _confusion_loo(measured)
    scores = _opening_scores(kb, heard, params, channel)
    data = {**report.to_json(), **scores.to_json()}
    if loo_rows:
        data["confusion_loo"] = loo_rows
    if args.out:
        Path(args.out).write_text(json.dumps(data, indent=1, ensure_ascii=False) + "\n")
    if settings.json:
        print(json.dumps(data, ensure_ascii=False))
    else:
        print("\n".join([report.table(), *scores.table_rows(), *([loo_text] if loo_text else [])]))
    return 0

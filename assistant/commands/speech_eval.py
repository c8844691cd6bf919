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
    p.add_argument("--calibrate", metavar="FILE",
                   help="also write the measured channel (per prompt kind and slot: right value, "
                        "other value, yes/no, unknown) to FILE, for run/chat --calibration")
    add_common_options(p)
    p.set_defaults(func=run)


def _vocabulary(settings: CommonSettings) -> Any:
    from reasoning.kb import KnowledgeBase
    from sim_world.office_map import load_map

    office = load_map(settings.map_path)
    state = settings.state_dir if settings.state_dir.exists() else Path(tempfile.mkdtemp())
    return KnowledgeBase.load(office, settings.kb_paths, state).vocabulary


def _write_calibration(path: Path, asr: str, vocabulary: Any, folder: Path,
                       heard: list[tuple[Any, Any, Any]]) -> None:
    """The channel measured on the folder's in-grammar files (`speech.calibration`)."""
    from speech.calibration import measure
    from speech.evaluation import truths

    made = f"speech-eval {folder.name} --asr {asr}"
    calibration = measure(asr, vocabulary, truths(heard), made=made)
    try:
        calibration.write(path)
    except OSError as exc:
        raise BadInputError(f"--calibrate {path}: cannot write ({exc})") from None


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
    vocabulary = _vocabulary(settings)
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
    if args.asr == "text":
        def recognise(path: Path, expect: Any, rec: Any) -> Any:
            return recognizer.recognize(rec.text if not rec.oov else path.stem, expect)
    else:
        frontend = AudioFrontend(recognizer)

        def recognise(path: Path, expect: Any, rec: Any) -> Any:
            return frontend.recognize(path, expect)

    heard: list[tuple[Any, Any, Any]] = []
    report = evaluate(recordings, vocabulary, recognizer.name, recognise, keep=heard)
    if args.calibrate:
        _write_calibration(Path(args.calibrate), recognizer.name, vocabulary, folder, heard)
    data = report.to_json()
    if args.out:
        Path(args.out).write_text(json.dumps(data, indent=1, ensure_ascii=False) + "\n")
    if settings.json:
        print(json.dumps(data, ensure_ascii=False))
    else:
        print(report.table())
    return 0

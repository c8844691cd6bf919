"""Scoring a recognitions folder: accuracy, word error rate, slot accuracy, rejection, speed.

Each WAV is decoded under the question it answers: a request sentence under REQUEST, a lone slot
value under that slot's ASK_SLOT, yes/no under a CONFIRM, and ``oov_*`` files under REQUEST
(the widest grammar, where rejecting is hardest).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import jiwer
import numpy as np

from bus.errors import BadInputError
from speech.phrases import normalise, spoken_forms
from speech.protocols import (
    SLOTS,
    Expectation,
    ObservationKind,
    PromptKind,
    Recognition,
    Vocabulary,
)
from speech.recordings import Recording, RecordingSet


@dataclass(frozen=True, slots=True)
class FileScore:
    """One file's result."""

    file: str
    expected: str
    heard: str
    expectation: str
    observation: str
    slots: Mapping[str, str]
    correct_text: bool
    correct_slots: bool
    oov: bool
    confidence: float
    audio_s: float
    decode_s: float
    latency_s: float
    error: str | None
    snr_db: float | None = None
    """The audio's level over its noise floor, where the back end measured it."""


@dataclass(slots=True)
class EvalReport:
    """Figures over a folder (rates in [0, 1]; None when no file of that kind)."""

    asr: str
    files: int
    in_grammar: int
    oov_files: int
    transcription_accuracy: float | None
    wer: float | None
    slot_accuracy: float | None
    false_rejection: float | None
    oov_rejection: float | None
    rtf: float | None
    latency_mean_s: float | None
    latency_p95_s: float | None
    errors: int
    rows: list[FileScore] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict."""
        out = asdict(self)
        out["rows"] = [dict(asdict(r), slots=dict(r.slots)) for r in self.rows]
        return out

    def table(self) -> str:
        """A short Markdown table of the figures."""
        def fmt(x: float | None, pct: bool = True) -> str:
            if x is None:
                return "-"
            return f"{100 * x:.1f}%" if pct else f"{x:.3f}"

        lines = [
            f"| {self.asr} | files | value |", "|---|---|---|",
            f"| transcription accuracy | {self.in_grammar} | {fmt(self.transcription_accuracy)} |",
            f"| word error rate | {self.in_grammar} | {fmt(self.wer)} |",
            f"| slot accuracy | {self.in_grammar} | {fmt(self.slot_accuracy)} |",
            f"| false rejection (in grammar -> unknown) | {self.in_grammar} "
            f"| {fmt(self.false_rejection)} |",
            f"| rejection of oov_* | {self.oov_files} | {fmt(self.oov_rejection)} |",
            f"| real-time factor | {self.files} | {fmt(self.rtf, False)} |",
            f"| end-of-speech to result, mean (s) | {self.files} "
            f"| {fmt(self.latency_mean_s, False)} |",
            f"| end-of-speech to result, p95 (s) | {self.files} "
            f"| {fmt(self.latency_p95_s, False)} |",
            f"| per-turn errors | {self.files} | {self.errors} |",
        ]
        return "\n".join(lines)


def expectation_for(rec: Recording, vocabulary: Vocabulary) -> Expectation:
    """The question a recording answers (see the module docstring)."""
    if rec.oov:
        return Expectation(PromptKind.REQUEST)
    if rec.answer is not None and not rec.slots:
        slot = next((s for s in SLOTS if vocabulary.values(s)), "item")
        values = vocabulary.values(slot)
        return Expectation(PromptKind.CONFIRM, slot=slot, value=values[0] if values else None)
    if len(rec.slots) == 1:
        (slot, value), = rec.slots.items()
        if rec.text in spoken_forms(slot, value):
            return Expectation(PromptKind.ASK_SLOT, slot=slot)
    return Expectation(PromptKind.REQUEST)


def _slots_right(rec: Recording, r: Recognition, expect: Expectation) -> bool:
    obs = r.observation
    if expect.kind is PromptKind.CONFIRM:
        want = ObservationKind.YES if rec.answer else ObservationKind.NO
        return obs.kind is want
    return obs.kind is ObservationKind.VALUES and dict(obs.slots) == dict(rec.slots)


def evaluate(recordings: RecordingSet, vocabulary: Vocabulary, asr: str,
             recognise: Callable[[Path, Expectation, Recording], Recognition],
             keep: list[tuple[Expectation, Recording, Recognition]] | None = None
             ) -> EvalReport:
    """Decode every recording and score it.

    Args:
        recordings: The folder.
        vocabulary: Symbols the grammars are built from.
        asr: Back-end name for the report.
        recognise: (path, expectation, recording) -> Recognition (e.g. an AudioFrontend).
        keep: If given, each file's (expectation, recording, recognition) is appended to it
            (what `truths` counts into a calibration).

    Raises:
        BadInputError: The folder has no recording.
    """
    if not recordings.recordings:
        raise BadInputError(f"{recordings.directory}: no recordings to evaluate")
    rows: list[FileScore] = []
    for rec in recordings.recordings:
        expect = expectation_for(rec, vocabulary)
        r = recognise(rec.path, expect, rec)
        if keep is not None:
            keep.append((expect, rec, r))
        heard = normalise(r.text)
        rows.append(FileScore(
            file=rec.path.name, expected=rec.text, heard=heard,
            expectation=expect.kind.value + (f":{expect.slot}" if expect.slot else ""),
            observation=r.observation.kind.value, slots=dict(r.observation.slots),
            correct_text=(not rec.oov) and heard == rec.text,
            correct_slots=(not rec.oov) and _slots_right(rec, r, expect),
            oov=rec.oov, confidence=r.observation.confidence, audio_s=r.audio_s,
            decode_s=r.decode_s, latency_s=r.latency_s, error=r.error, snr_db=r.snr_db,
        ))
    return summarise(rows, asr)


def truths(heard: Iterable[tuple[Expectation, Recording, Recognition]]
           ) -> Iterator[tuple[PromptKind, dict[str, str | bool], Recognition]]:
    """What `speech.calibration.measure` counts, per in-grammar file decoded.

    From (expectation, recording, recognition): the prompt kind, the truth per slot and the
    recognition; a confirmation's truth is True for yes.
    """
    for expect, rec, result in heard:
        if rec.oov:
            continue
        if expect.kind is PromptKind.CONFIRM:
            yield expect.kind, {str(expect.slot): bool(rec.answer)}, result
        else:
            yield expect.kind, dict(rec.slots), result


def summarise(rows: list[FileScore], asr: str) -> EvalReport:
    """Figures over per-file scores."""
    ing = [r for r in rows if not r.oov]
    oov = [r for r in rows if r.oov]

    def rate(xs: list[bool]) -> float | None:
        return float(np.mean(xs)) if xs else None

    wer = None
    refs = [r.expected for r in ing if r.expected]
    hyps = [r.heard for r in ing if r.expected]
    if refs:
        wer = float(jiwer.wer(refs, hyps))
    audio = sum(r.audio_s for r in rows)
    lat = np.array([r.latency_s for r in rows if r.audio_s > 0 and r.error is None])
    return EvalReport(
        asr=asr, files=len(rows), in_grammar=len(ing), oov_files=len(oov),
        transcription_accuracy=rate([r.correct_text for r in ing]), wer=wer,
        slot_accuracy=rate([r.correct_slots for r in ing]),
        false_rejection=rate([r.observation == "unknown" for r in ing]),
        oov_rejection=rate([r.observation == "unknown" for r in oov]),
        rtf=(sum(r.decode_s for r in rows) / audio) if audio > 0 else None,
        latency_mean_s=float(lat.mean()) if lat.size else None,
        latency_p95_s=float(np.percentile(lat, 95)) if lat.size else None,
        errors=sum(r.error is not None for r in rows), rows=rows,
    )

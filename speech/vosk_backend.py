"""vosk recogniser (the only vosk importer): a JSON phrase-list grammar per question.

The model comes from `--vosk-model DIR` or VOSK_MODEL_PATH; vosk is never asked to download one
and its logging is silenced. Models with a dynamic graph (``graph/HCLr.fst`` + ``graph/Gr.fst``)
honour the phrase-list grammar; models with a static ``HCLG.fst`` ignore it, which is detected
from the model folder and reported (`grammar_supported`, `notice`). Either way results are
snapped onto the question's phrases: vosk's grammar is a loop over phrases, so speech outside the
grammar comes out as a string of several phrases (or ``[unk]``), which does not snap and is
UNKNOWN. Confidence is the mean of vosk's word confidences.

Every grammar word is checked with the model's word lookup at start-up; a missing word is a
ConfigError naming it, unless ``allow_missing_words`` (then phrases with such words are dropped
and listed in `dropped_words`; used for models of other languages, e.g. the Korean test model).
"""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

import vosk

from bus.errors import BackendUnavailableError, ConfigError, KrrError
from speech.audio import TARGET_RATE, utterance_samples
from speech.grammar import build_grammar
from speech.interpret import interpret
from speech.phrases import PhraseIndex, normalise
from speech.protocols import (
    SLOTS,
    Audio,
    Expectation,
    Observation,
    PromptKind,
    Recognition,
    Vocabulary,
)
from speech.vad import find_utterance

vosk.SetLogLevel(-1)
_UNK = "[unk]"


def _key(expect: Expectation) -> str:
    return "request" if expect.kind is PromptKind.REQUEST else f"{expect.kind.value}_{expect.slot}"


def load_model(path: Path | str) -> vosk.Model:
    """Load a vosk model folder (never downloads).

    Raises:
        BackendUnavailableError: The folder is missing or not a vosk model.
    """
    p = Path(path)
    hint = "use --asr pocketsphinx (bundled English model) or --asr text"
    if not p.is_dir():
        raise BackendUnavailableError(f"vosk: model folder {p} does not exist; {hint}")
    if not (p / "am" / "final.mdl").is_file() and not (p / "final.mdl").is_file():
        raise BackendUnavailableError(f"vosk: {p} is not a vosk model (no am/final.mdl); {hint}")
    try:
        return vosk.Model(model_path=str(p))
    except Exception as exc:  # vosk raises a bare Exception when Kaldi refuses the model
        raise BackendUnavailableError(f"vosk: cannot load model {p} ({exc}); {hint}") from None


def supports_grammar(path: Path | str) -> bool:
    """Whether a model folder has a dynamic graph (so phrase-list grammars take effect)."""
    g = Path(path) / "graph"
    return (g / "HCLr.fst").is_file() and (g / "Gr.fst").is_file()


def _edit_distance(a: list[str], b: list[str]) -> int:
    row = list(range(len(b) + 1))
    for i, x in enumerate(a, 1):
        prev, row[0] = row[:], i
        for j, y in enumerate(b, 1):
            row[j] = min(prev[j] + 1, row[j - 1] + 1, prev[j - 1] + (x != y))
    return row[-1]


def snap(text: str, phrases: tuple[str, ...], tolerance: float = 0.34) -> str | None:
    """The grammar phrase a hypothesis means, or None when it is not close to any.

    Exact matches win; otherwise the phrase with the fewest word edits, if the edits are at most
    `tolerance` of its length (so one slip in a three-word phrase is tolerated, junk is not).
    """
    words = normalise(text).split()
    if not words:
        return None
    joined = " ".join(words)
    if joined in phrases:
        return joined
    best, best_d = None, None
    for phrase in phrases:
        d = _edit_distance(words, phrase.split())
        if best_d is None or d < best_d:
            best, best_d = phrase, d
    if best is None or best_d is None or best_d > tolerance * len(best.split()):
        return None
    return best


class _Question:
    def __init__(self, phrases: tuple[str, ...], recognizer: vosk.KaldiRecognizer) -> None:
        self.phrases = phrases
        self.recognizer = recognizer


class VoskStream:
    """One utterance fed to vosk incrementally."""

    def __init__(self, owner: VoskRecognizer, expect: Expectation) -> None:
        """Start an utterance (holds the owner's lock until `finish`)."""
        self._owner, self._expect = owner, expect
        question = owner._question(expect)
        owner._lock.acquire()
        self._q = question
        self._q.recognizer.Reset()
        self._samples, self._busy, self._open = 0, 0.0, True

    def feed(self, samples: bytes, whole: bool = False) -> None:
        """Decode a chunk of 16 kHz mono int16 bytes."""
        if not self._open or not samples:
            return
        t0 = time.perf_counter()
        self._q.recognizer.AcceptWaveform(samples)
        self._samples += len(samples) // 2
        self._busy += time.perf_counter() - t0

    def finish(self) -> Recognition:
        """End the utterance and return its (snapped) recognition."""
        if not self._open:
            raise RuntimeError("stream already finished")
        t0 = time.perf_counter()
        try:
            result = json.loads(self._q.recognizer.FinalResult() or "{}")
        finally:
            self._open = False
            self._owner._lock.release()
        text = str(result.get("text", ""))
        words = result.get("result") or []
        confs = [float(w.get("conf", 0.0)) for w in words if isinstance(w, dict)]
        confidence = sum(confs) / len(confs) if confs else 0.0
        phrase = snap(text, self._q.phrases) if _UNK not in text else None
        if phrase is None:
            observation = Observation.unknown()
        else:
            observation = interpret(phrase, self._expect, self._owner.index, confidence)
        spent = time.perf_counter() - t0
        self._busy += spent
        return Recognition(observation, text, self._owner.name,
                           audio_s=self._samples / TARGET_RATE, decode_s=self._busy,
                           latency_s=spent)


class VoskRecognizer:
    """Grammar-constrained recognition with a vosk model (see the module docstring)."""

    name = "vosk"

    def __init__(self, vocabulary: Vocabulary, model: Path | str | vosk.Model,
                 allow_missing_words: bool = False) -> None:
        """Load the model (or share a loaded one) and build and check every question's grammar.

        Args:
            vocabulary: The knowledge base's items, rooms and persons.
            model: Model folder, or a `vosk.Model` already loaded (tests share one).
            allow_missing_words: Drop phrases with words the model lacks instead of failing.

        Raises:
            BackendUnavailableError: No usable model.
            ConfigError: A grammar word is not in the model (names it), or a question has no
                phrase left.
        """
        if isinstance(model, vosk.Model):
            self.model, self.model_path = model, None
            self.grammar_supported = True
        else:
            self.model_path = Path(model)
            self.model = load_model(self.model_path)
            self.grammar_supported = supports_grammar(self.model_path)
        self.notice = None if self.grammar_supported else (
            f"vosk: model {self.model_path} has a static graph and ignores grammars; "
            "results are only snapped onto each question's phrases"
        )
        self.vocabulary = vocabulary
        self.index = PhraseIndex.build(vocabulary)
        self.allow_missing_words = allow_missing_words
        self.dropped_words: set[str] = set()
        self._lock = threading.Lock()
        self._questions: dict[str, _Question] = {}
        self._has_unk = self._known(_UNK)
        for expect in _shapes():
            self._question(expect)

    def _known(self, word: str) -> bool:
        return int(self.model.vosk_model_find_word(word)) >= 0

    def _question(self, expect: Expectation) -> _Question:
        key = _key(expect)
        if key in self._questions:
            return self._questions[key]
        grammar = build_grammar(expect, self.vocabulary)
        words = {w for p in grammar.phrases for w in p.split()}
        missing = sorted(w for w in words if not self._known(w))
        if missing and not self.allow_missing_words:
            raise ConfigError(
                "vosk: grammar word(s) not in the model's vocabulary: "
                + ", ".join(repr(w) for w in missing)
                + " (use --asr pocketsphinx, or a model that knows them)"
            )
        self.dropped_words |= set(missing)
        bad = set(missing)
        phrases = tuple(p for p in grammar.phrases if not bad.intersection(p.split()))
        if not phrases:
            raise ConfigError(f"vosk: no phrase of the {key} question is in the model")
        spec = [*phrases, _UNK] if self._has_unk else list(phrases)
        if self.grammar_supported:
            rec = vosk.KaldiRecognizer(self.model, float(TARGET_RATE),
                                       json.dumps(spec, ensure_ascii=False))
        else:
            rec = vosk.KaldiRecognizer(self.model, float(TARGET_RATE))
        rec.SetWords(True)
        question = _Question(phrases, rec)
        self._questions[key] = question
        return question

    def phrases(self, expect: Expectation) -> tuple[str, ...]:
        """The phrase list used for an expectation (after dropping unknown words)."""
        return self._question(expect).phrases

    def stream(self, expect: Expectation) -> VoskStream:
        """Start decoding one utterance incrementally."""
        return VoskStream(self, expect)

    def recognize(self, utterance: Audio | str, expect: Expectation) -> Recognition:
        """Decode one whole utterance; bad input gives UNKNOWN with an error."""
        start = time.perf_counter()
        try:
            samples = utterance_samples(utterance, self.name)
            if find_utterance(samples, TARGET_RATE) is None:  # silence
                return Recognition(Observation.unknown(), "", self.name,
                                   audio_s=len(samples) / TARGET_RATE,
                                   decode_s=time.perf_counter() - start)
            stream = self.stream(expect)
        except (TypeError, ValueError, KrrError) as exc:
            return Recognition(Observation.unknown(), "", self.name,
                               decode_s=time.perf_counter() - start,
                               error=" ".join(str(exc).split()))
        stream.feed(samples.tobytes())
        return stream.finish()


def _shapes() -> list[Expectation]:
    out = [Expectation(PromptKind.REQUEST)]
    for slot in SLOTS:
        out += [Expectation(PromptKind.ASK_SLOT, slot=slot),
                Expectation(PromptKind.CONFIRM, slot=slot)]
    return out

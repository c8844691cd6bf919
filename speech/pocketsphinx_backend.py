"""pocketsphinx recogniser (the only pocketsphinx importer): a JSGF grammar per question.

Decoding uses the wheel's bundled US-English model with one JSGF search per question shape
(request, ask-slot, confirm per slot). Lattice best-path rescoring is off: with FSG searches it
often returns a path that does not end in a final state.

Out-of-grammar rejection and confidence. A grammar path that does not reach a final state is
rejected. Otherwise the statistic is the grammar path's score per frame, ``r = score / frames``
(pocketsphinx's log base 1.0001; its acoustic scores are normalised to the best senone of each
frame, so ``r`` says how far the best grammar path falls below the frame-wise best), and
``r < score_threshold`` gives UNKNOWN. The confidence is ``sigmoid((r - threshold) /
confidence_scale - noise_weight * max(0, clear_snr_db - snr))``, where ``snr`` is the
utterance's level over its noise floor: the grammar score does not see noise, but a noisy
recording is misheard more often at the same score.

The first utterance is decoded twice. pocketsphinx normalises the cepstra by a running mean it
updates after each utterance, and the first starts from the model's default mean, far from a
given microphone's or voice's: a clean "a coke for bob to room two" (espeak-ng en-us+f3)
scores 0.86 decoded first and 0.95 decoded again (0.73 and 0.91 without the dither below),
a middling confidence against a clear one. The first pass only updates the mean; every later
utterance starts from the mean the earlier ones left.

The audio is dithered (`PocketsphinxSettings.noise_floor`) before either decoder sees it, and
the confidence falls with the utterance's noise (`noise_weight`).

With ``phone_loop=True`` the utterance is also decoded in step by a free context-independent
phone loop, and the statistic becomes ``(score_grammar - score_phone_loop) / frames`` against
`reject_threshold`. That costs 2.8x the CPU and, on held-out espeak-ng speech (other voices,
rate 180, 10 dB noise, single out-of-grammar words under slot grammars), rejected less
out-of-grammar speech (74 % vs 79 %) at the same false rejection (2.4 %), so it is off by
default. `benchmarks/bench_speech.py` prints both.
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pocketsphinx

from bus.errors import BackendUnavailableError, ConfigError, KrrError
from speech.audio import TARGET_RATE, duration_s, utterance_samples
from speech.grammar import Grammar, all_words, build_grammar
from speech.interpret import interpret
from speech.phrases import PhraseIndex
from speech.pronounce import pronunciations
from speech.protocols import (
    Audio,
    Expectation,
    Observation,
    PromptKind,
    Recognition,
    Vocabulary,
)
from speech.vad import find_utterance, level_snr_db

_LOG_BASE = 1.0001
#: Default threshold on the grammar path's score per frame. Calibrated on the espeak-ng set of
#: benchmarks/bench_speech.py (clean and 20 dB noise, 3 voices): the lowest in-grammar file
#: scored -39.3 and 96 % of out-of-grammar sentences scored below -39.8; -40 leaves a margin
#: (measured before the dither of `PocketsphinxSettings.noise_floor`, which lifts clean scores:
#: the clean set now rejects 92 % of its out-of-grammar files, docs/benchmarks.md).
DEFAULT_SCORE_THRESHOLD = -40.0
#: Default threshold on the grammar-vs-phone-loop ratio per frame (with ``phone_loop=True``).
DEFAULT_REJECT_THRESHOLD = -5.0
NOISE_WEIGHT = 0.1
"""The default `PocketsphinxSettings.noise_weight`. The grammar score alone does not tell a
noisy recording from a clean one (the calibration's 10 dB requests score a median 0.975, the
clean ones 0.977), yet at 10 dB one person in nine is misheard and in clean audio none is.
Chosen by the leave-one-out log-loss of the heard values over the calibration set
(`benchmarks/bench_noise_weight.py`)."""
DITHER_SEED = 0
"""Seed of each utterance's dither (`PocketsphinxSettings.noise_floor`): the same for every
utterance, so decoding is a function of the audio and the decoders' state alone."""


def noise_lowered(z: float, snr_db: float, settings: PocketsphinxSettings) -> float:
    """The confidence of an utterance heard at `snr_db` over its noise floor.

    `z` is the grammar statistic's sigmoid argument, ``(r - threshold) / confidence_scale``.
    """
    z -= settings.noise_weight * max(0.0, settings.clear_snr_db - snr_db)
    z = max(-50.0, min(50.0, z))
    return 1.0 / (1.0 + math.exp(-z))


def _raw_score(hyp: object) -> float:
    # The binding returns logmath.exp(score); take it back to log base 1.0001.
    score = float(getattr(hyp, "score", 0.0))
    return math.log(max(score, 1e-300)) / math.log(_LOG_BASE)


def _search_name(expect: Expectation) -> str:
    if expect.kind is PromptKind.REQUEST:
        return "request"
    return f"{expect.kind.value}_{expect.slot}"


@dataclass(frozen=True, slots=True)
class PocketsphinxSettings:
    """Tuning of the pocketsphinx recogniser."""

    score_threshold: float = DEFAULT_SCORE_THRESHOLD
    """Grammar score per frame below which speech counts as out of grammar."""
    reject_threshold: float = DEFAULT_REJECT_THRESHOLD
    """With the phone loop: per-frame grammar-vs-phone-loop ratio below which speech is rejected."""
    confidence_scale: float = 4.0
    """Spread of the sigmoid that maps the statistic to a confidence, in score units per frame.
    4 spreads the calibration set's accepted recognitions (scripts/calibrate.sh: 20, 10 and
    5 dB) over the confidence bins of `speech.calibration.BIN_EDGES`, whose accuracy differs
    (100 % in the top bin, 97 %, 86 % and 38 % below it, with `noise_weight`); at 2 nearly all
    of them fell in the top bin, so the confidence said nothing to the dialog."""
    noise_floor: float = 16.0
    """Standard deviation, in int16 units, of the white noise added to the audio before it is
    decoded (16: -66 dBFS, about a quiet microphone's own noise; 0: none). Dither, as ASR
    front ends use it: the acoustic model was trained on real recordings, which never go
    digitally silent, and in the digital silence of synthesised speech the grammar path
    scores poorly. The project's clean espeak-ng requests scored a median confidence of 0.87
    (one rejected) without it and 0.98 with it, like the same requests at 20 dB SNR (0.99);
    under real microphone noise it changes nothing. The noise is seeded per utterance, so a
    clip decodes the same however it is cut into chunks."""
    noise_weight: float = NOISE_WEIGHT
    """How much a noisy utterance's confidence falls: the sigmoid's argument drops by this much
    per dB that its level over the noise floor (`speech.vad.level_snr_db`) is below
    `clear_snr_db` (0: the confidence is the grammar score's alone)."""
    clear_snr_db: float = 25.0
    """The level over the noise floor above which noise no longer lowers the confidence: the
    calibration set's 20 dB files read 25-27 and are all heard right."""
    phone_beam: float = 1e-20
    """Beam of the phone-loop decoder (narrow: it only needs a reference score)."""
    phone_loop: bool = False
    """Reject against a second, phone-loop decoding instead of the grammar score alone (about
    2.8x the CPU; see the module docstring for why it is off by default)."""
    model_dir: Path | None = None
    """Acoustic model folder (None: the wheel's bundled en-us model)."""
    dictionary: Path | None = None
    """Pronunciation dictionary (None: the bundled cmudict-en-us.dict)."""
    pronounce_missing: bool = True
    """Give grammar words the dictionary lacks (names such as "zainab") espeak-ng's
    pronunciation in CMU phones (`speech.pronounce`); False: a ConfigError naming them."""


class PocketsphinxStream:
    """One utterance being decoded incrementally (feed chunks as they arrive, then finish)."""

    def __init__(self, owner: PocketsphinxRecognizer, expect: Expectation) -> None:
        """Start an utterance on both decoders (the owner's lock is held until `finish`)."""
        self._owner = owner
        self._expect = expect
        self._samples = 0
        self._started = time.perf_counter()
        self._busy = 0.0
        self._dither = np.random.default_rng(DITHER_SEED)
        self._odd = b""
        """A chunk's last byte when its length was odd (half a sample, the next chunk ends it)."""
        self._fed: list[bytes] = []
        """The dithered audio fed so far: its level over the noise floor, and the second decode
        of the recogniser's first utterance."""
        owner._lock.acquire()
        try:
            owner._grammar_decoder.activate_search(owner._ensure_search(expect))
            owner._grammar_decoder.start_utt()
            if owner._phone_decoder is not None:
                owner._phone_decoder.start_utt()
        except BaseException:
            owner._lock.release()
            raise
        self._first = not owner._mean_adapted
        """Whether this is the recogniser's first utterance (decoded twice)."""
        self._open = True

    def feed(self, samples: bytes, whole: bool = False) -> None:
        """Decode a chunk of 16 kHz mono int16 bytes (`whole`: it is the entire utterance)."""
        if not self._open or not samples:
            return
        t0 = time.perf_counter()
        samples = self._dithered(samples)
        if not samples:
            return
        self._owner._grammar_decoder.process_raw(samples, False, whole)
        if self._owner._phone_decoder is not None:
            self._owner._phone_decoder.process_raw(samples, False, whole)
        self._fed.append(samples)
        self._samples += len(samples) // 2
        self._busy += time.perf_counter() - t0

    def _dithered(self, samples: bytes) -> bytes:
        """The chunk with the noise floor added (`PocketsphinxSettings.noise_floor`)."""
        sd = self._owner.settings.noise_floor
        if sd <= 0:
            return samples
        data = self._odd + samples if self._odd else samples
        cut = len(data) - len(data) % 2
        self._odd = data[cut:]
        pcm = np.frombuffer(data[:cut], dtype="<i2").astype(np.float64)
        pcm += self._dither.normal(0.0, sd, pcm.size)
        return np.clip(np.rint(pcm), -32768, 32767).astype("<i2").tobytes()

    def finish(self) -> Recognition:
        """End the utterance and return its recognition (UNKNOWN when rejected)."""
        if not self._open:
            raise RuntimeError("stream already finished")
        owner = self._owner
        t0 = time.perf_counter()
        try:
            g, p = owner._grammar_decoder, owner._phone_decoder
            g.end_utt()
            if p is not None:
                p.end_utt()
            fed = b"".join(self._fed)
            if self._first and fed:  # the first utterance: decode again from the updated mean
                for d in (g, p):
                    if d is not None:
                        d.start_utt()
                        d.process_raw(fed, False, True)
                        d.end_utt()
                owner._mean_adapted = True
            frames = max(1, int(g.n_frames()))
            hyp = g.hyp()
            text = hyp.hypstr if hyp is not None else ""
            fsg = g.get_fsg(_search_name(self._expect))
            accepted = bool(text) and fsg is not None and bool(fsg.accept(text))
            s = owner.settings
            if p is None:
                threshold = s.score_threshold
                ratio = _raw_score(hyp) / frames if accepted else -math.inf
            else:
                threshold = s.reject_threshold
                phone = p.hyp()
                ratio = (
                    (_raw_score(hyp) - _raw_score(phone)) / frames
                    if accepted and phone is not None
                    else -math.inf
                )
        finally:
            self._open = False
            owner._lock.release()
        snr = level_snr_db(np.frombuffer(fed[:len(fed) // 2 * 2], dtype="<i2"), TARGET_RATE)
        confidence = (0.0 if ratio == -math.inf
                      else noise_lowered((ratio - threshold) / s.confidence_scale, snr, s))
        if accepted and ratio >= threshold:
            observation = interpret(text, self._expect, owner.index, confidence)
        else:
            observation = Observation.unknown()
        end = time.perf_counter()
        self._busy += end - t0
        return Recognition(
            observation, text, owner.name,
            audio_s=self._samples / TARGET_RATE,
            decode_s=self._busy,
            latency_s=end - t0,
            snr_db=snr,
        )


class PocketsphinxRecognizer:
    """Grammar-constrained recognition with pocketsphinx (see the module docstring)."""

    name = "pocketsphinx"

    def __init__(self, vocabulary: Vocabulary, settings: PocketsphinxSettings | None = None,
                 extra_words: Mapping[str, str] | None = None) -> None:
        """Load the model, add extra pronunciations and check every grammar word.

        Args:
            vocabulary: The knowledge base's items, rooms and persons.
            settings: Tuning (None: defaults).
            extra_words: word -> ARPAbet phones for words the dictionary lacks
                (e.g. ``{"dana": "D EY N AH"}``).

        Raises:
            BackendUnavailableError: The model cannot be loaded.
            ConfigError: A grammar word is not in the dictionary and cannot be pronounced
                (the message names it).
        """
        self.settings = settings or PocketsphinxSettings()
        self.vocabulary = vocabulary
        self.index = PhraseIndex.build(vocabulary)
        self._lock = threading.Lock()
        self._mean_adapted = False
        """Whether an utterance has updated the decoders' cepstral mean (module docstring)."""
        self._grammars: dict[str, Grammar] = {}
        base: dict[str, object] = {"lm": None, "loglevel": "FATAL", "bestpath": False}
        if self.settings.model_dir is not None:
            base["hmm"] = str(self.settings.model_dir)
        if self.settings.dictionary is not None:
            base["dict"] = str(self.settings.dictionary)
        try:
            self._grammar_decoder = pocketsphinx.Decoder(**base)
            self._phone_decoder: pocketsphinx.Decoder | None = None
            if self.settings.phone_loop:  # only then: a second model load at start-up
                beam = self.settings.phone_beam
                self._phone_decoder = pocketsphinx.Decoder(**base, beam=beam, pbeam=beam)
                model = self.settings.model_dir or Path(pocketsphinx.get_model_path()) / "en-us"
                phone_lm = Path(pocketsphinx.get_model_path()) / "en-us" / "en-us-phone.lm.bin"
                if self.settings.model_dir is not None:
                    phone_lm = Path(model).parent / "en-us-phone.lm.bin"
                self._phone_decoder.add_allphone_file("phones", str(phone_lm))
                self._phone_decoder.activate_search("phones")
        except (RuntimeError, ValueError, OSError) as exc:
            raise BackendUnavailableError(
                f"pocketsphinx: cannot load its model ({exc}); use --asr text"
            ) from None
        self._add_words(extra_words or {})
        missing = sorted(w for w in all_words(vocabulary)
                         if self._grammar_decoder.lookup_word(w) is None)
        self.pronounced: Mapping[str, str] = {}
        """Words the dictionary lacked, with the phones espeak-ng gave them."""
        if missing and self.settings.pronounce_missing:
            try:
                self.pronounced = pronunciations(missing)
            except ConfigError as exc:
                raise ConfigError(f"pocketsphinx: grammar word(s) not in the pronunciation "
                                  f"dictionary, and {exc}") from None
            self._add_words(self.pronounced)
        elif missing:
            raise ConfigError(
                "pocketsphinx: grammar word(s) not in the pronunciation dictionary: "
                + ", ".join(repr(w) for w in missing)
                + " (rename the symbol in the knowledge base or pass a pronunciation)"
            )
        for expect in _shapes(vocabulary):
            self._ensure_search(expect)

    def _add_words(self, words: Mapping[str, str]) -> None:
        for word, phones in words.items():
            try:
                self._grammar_decoder.add_word(word, phones, True)
            except RuntimeError:
                raise ConfigError(
                    f"pocketsphinx: cannot add word {word!r} with phones {phones!r}"
                ) from None

    def _ensure_search(self, expect: Expectation) -> str:
        name = _search_name(expect)
        if name not in self._grammars:
            grammar = build_grammar(expect, self.vocabulary)
            try:
                self._grammar_decoder.add_jsgf_string(name, grammar.jsgf)
            except (ValueError, RuntimeError) as exc:
                raise ConfigError(f"pocketsphinx: bad grammar for {name}: {exc}") from None
            self._grammars[name] = grammar
        return name

    def grammar(self, expect: Expectation) -> Grammar:
        """The grammar used for an expectation."""
        return self._grammars[self._ensure_search(expect)]

    def stream(self, expect: Expectation) -> PocketsphinxStream:
        """Start decoding one utterance incrementally (used by the audio front end)."""
        return PocketsphinxStream(self, expect)

    def recognize(self, utterance: Audio | str, expect: Expectation) -> Recognition:
        """Decode one whole utterance; bad input or a bad expectation gives UNKNOWN with error."""
        start = time.perf_counter()
        try:
            samples = utterance_samples(utterance, self.name)
            if expect.kind is not PromptKind.REQUEST and expect.slot not in ("item", "room",
                                                                            "person"):
                raise ValueError(f"expectation {expect.kind.value} has no known slot")
        except (TypeError, ValueError, KrrError) as exc:  # bad input is data for this turn
            return Recognition(Observation.unknown(), "", self.name,
                               decode_s=time.perf_counter() - start, error=_one_line(exc))
        if find_utterance(samples, TARGET_RATE) is None:  # silence: the grammar would invent words
            return Recognition(Observation.unknown(), "", self.name,
                               audio_s=len(samples) / TARGET_RATE,
                               decode_s=time.perf_counter() - start)
        stream = self.stream(expect)
        try:
            stream.feed(samples.tobytes(), whole=True)
        except RuntimeError as exc:
            stream.finish()
            return Recognition(Observation.unknown(), "", self.name,
                               decode_s=time.perf_counter() - start,
                               error=f"decoder failed: {_one_line(exc)}")
        rec = stream.finish()
        return dataclasses.replace(rec, audio_s=duration_s(Audio(samples, TARGET_RATE)))


def _shapes(vocabulary: Vocabulary) -> list[Expectation]:
    out = [Expectation(PromptKind.REQUEST)]
    for slot in ("item", "room", "person"):
        out.append(Expectation(PromptKind.ASK_SLOT, slot=slot))
        out.append(Expectation(PromptKind.CONFIRM, slot=slot))
    return out


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__

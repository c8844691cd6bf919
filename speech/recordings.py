"""Folders of recorded answers: synthesising them with espeak-ng, and finding the one to play.

A recordings folder holds WAV files named by their expected text, which is all a person needs to
make one by hand: ``a coke for bob to office two.wav``, ``coke.wav``, ``office two.wav``,
``bob.wav``, ``yes.wav``, ``no.wav``, and ``oov_<anything>.wav`` for unrelated speech. Variants
of the same text carry a ``__<tag>`` suffix (``yes__en-gb.wav``); the tag is ignored.

`RecordingSet` maps what a simulated person would answer to a question (given their true
request) to one of these files; `synthesise_recordings` writes such a folder with espeak-ng.
"""

from __future__ import annotations

import tempfile
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bus.errors import BadInputError
from speech.audio import read_wav, write_wav
from speech.espeak import espeak
from speech.phrases import NO_FORMS, YES_FORMS, PhraseIndex, normalise, request_sentence, say
from speech.protocols import SLOTS, Audio, Expectation, PromptKind, Vocabulary

#: Unrelated utterances written as oov_<key>.wav.
OOV_SENTENCES: Mapping[str, str] = {
    "weather": "what is the weather like today",
    "joke": "tell me a joke",
    "music": "play some music",
    "hello": "hello there how are you",
    "window": "open the window please",
    "turtles": "i like turtles very much",
    "meeting": "when does the meeting start",
    "parking": "where can i park my car",
    "lights": "turn off the lights in the hall",
    "lunch": "what is for lunch tomorrow",
    "printer": "the printer is out of paper again",
    "thanks": "thank you very much",
}
VARIANT_SEP = "__"


def expected_text(path: Path) -> str:
    """The expected text of a recording from its file name ("" for oov_ files)."""
    stem = path.stem.split(VARIANT_SEP, 1)[0]
    return "" if stem.lower().startswith("oov_") else normalise(stem)


def is_oov(path: Path) -> bool:
    """Whether a recording is unrelated speech (``oov_*.wav``)."""
    return path.stem.lower().startswith("oov_")


def espeak_wav(text: str, path: Path | str, voice: str = "en-us", rate: int = 150) -> None:
    """Synthesise `text` to a WAV file with the espeak-ng command line.

    Raises:
        BackendUnavailableError: espeak-ng is not installed or fails.
    """
    espeak(["-v", voice, "-s", str(int(rate)), "-w", str(path), text], f"voice {voice!r}",
           timeout=60)


def mix_noise(audio: Audio, snr_db: float, rng: np.random.Generator) -> Audio:
    """Add white noise at a signal-to-noise ratio (dB, over the whole clip)."""
    x = audio.samples.astype(np.float64)
    power = float(np.mean(x * x)) or 1.0
    noise = rng.normal(0.0, np.sqrt(power / (10.0 ** (snr_db / 10.0))), size=x.shape)
    y = np.clip(np.round(x + noise), -32768, 32767).astype(np.int16)
    return Audio(y, audio.sample_rate)


def _every_request(vocabulary: Vocabulary) -> list[tuple[str, str, str]]:
    """Every (item, room, person), item-major then room then person."""
    return [(i, r, p) for i in vocabulary.items for r in vocabulary.rooms
            for p in vocabulary.persons]


def recording_texts(vocabulary: Vocabulary,
                    requests: Iterable[tuple[str, str, str]] | None = None) -> list[str]:
    """The texts a full recordings folder holds (requests, every slot value, yes, no)."""
    if requests is None:
        requests = _every_request(vocabulary)
    texts = [request_sentence(i, r, p) for i, r, p in requests]
    texts += [say(slot, v) for slot in SLOTS for v in vocabulary.values(slot)]
    texts += ["yes", "no"]
    return list(dict.fromkeys(texts))


#: Request sentences a recordings folder holds at most by default (the building has 7,500).
MAX_REQUESTS = 300


def sample_requests(vocabulary: Vocabulary, n: int, rng: np.random.Generator
                    ) -> list[tuple[str, str, str]]:
    """Every request when there are at most `n`, else `n` of them naming every value.

    The sample walks shuffled lists of items, rooms and persons side by side (reshuffled each
    time one runs out), so with `n` at least the largest slot every item, room and person is in
    some request sentence.
    """
    every = _every_request(vocabulary)
    if len(every) <= n:
        return every
    pools = [list(vocabulary.items), list(vocabulary.rooms), list(vocabulary.persons)]
    orders: list[list[str]] = [[], [], []]
    chosen: dict[tuple[str, str, str], None] = {}
    while len(chosen) < n:
        for k, pool in enumerate(pools):
            if not orders[k]:
                orders[k] = [pool[j] for j in rng.permutation(len(pool))]
        item, room, person = (order.pop() for order in orders)
        chosen[(item, room, person)] = None
    return list(chosen)


def synthesise_recordings(directory: Path | str, vocabulary: Vocabulary,
                          voices: Sequence[str] = ("en-us",), rate: int = 150,
                          noise_snr_db: float | Sequence[float] | None = None,
                          rng: np.random.Generator | None = None,
                          requests: Iterable[tuple[str, str, str]] | None = None,
                          oov: bool = True) -> list[Path]:
    """Write a recordings folder with espeak-ng (one file per text, voice and noise level).

    Args:
        directory: Folder to write (created).
        vocabulary: Symbols to speak.
        voices: espeak-ng voices; the first gets plain names, others a ``__<voice>`` suffix.
        rate: Speaking rate (words per minute).
        noise_snr_db: Mix white noise at this SNR (None: clean, kept at espeak's 22.05 kHz);
            several SNRs: one file per SNR, each with a ``__snr<dB>`` suffix and its own noise.
        rng: Random generator for the noise (required with `noise_snr_db`).
        requests: (item, room, person) triples to record (None: all of them).
        oov: Also write the ``oov_*`` files.

    Returns:
        The files written.
    """
    out_dir = Path(directory)
    out_dir.mkdir(parents=True, exist_ok=True)
    if noise_snr_db is not None and rng is None:
        raise ValueError("noise_snr_db needs an rng")
    snrs: tuple[float, ...] = () if noise_snr_db is None else (
        (float(noise_snr_db),) if isinstance(noise_snr_db, int | float)
        else tuple(float(x) for x in noise_snr_db))
    tags = [VARIANT_SEP + f"snr{x:g}" for x in snrs] if len(snrs) > 1 else [""] * len(snrs)
    jobs = [(t, t) for t in recording_texts(vocabulary, requests)]
    if oov:
        jobs += [(f"oov_{k}", t) for k, t in OOV_SENTENCES.items()]
    written: list[Path] = []
    with tempfile.TemporaryDirectory() as tmp:
        for k, voice in enumerate(voices):
            suffix = "" if k == 0 else VARIANT_SEP + voice.replace("+", "-")
            for name, text in jobs:
                if not snrs:
                    path = out_dir / f"{name}{suffix}.wav"
                    espeak_wav(text, path, voice, rate)
                    written.append(path)
                    continue
                assert rng is not None  # raised above: noise needs an rng
                raw = Path(tmp) / "x.wav"
                espeak_wav(text, raw, voice, rate)
                clean = read_wav(raw)  # once: mix_noise copies, each SNR draws its own noise
                for snr, tag in zip(snrs, tags, strict=True):
                    path = out_dir / f"{name}{suffix}{tag}.wav"
                    write_wav(path, mix_noise(clean, snr, rng))
                    written.append(path)
    return written


@dataclass(frozen=True, slots=True)
class Recording:
    """One file of a recordings folder and what it says."""

    path: Path
    text: str
    """Expected text, normalised ("" for oov)."""
    slots: Mapping[str, str]
    """Slot values the text names."""
    answer: bool | None
    """True for a yes form, False for a no form, None otherwise."""
    oov: bool


class RecordingSet:
    """The recordings of a folder, indexed by what they answer."""

    def __init__(self, recordings: Sequence[Recording], directory: Path) -> None:
        """Use `RecordingSet.load`."""
        self.recordings = tuple(recordings)
        self.directory = directory

    @classmethod
    def load(cls, directory: Path | str, vocabulary: Vocabulary) -> RecordingSet:
        """Read a folder's file names (the audio is read only when played).

        Raises:
            BadInputError: The folder does not exist or holds no WAV file.
        """
        d = Path(directory)
        if not d.is_dir():
            raise BadInputError(f"{d}: recordings folder does not exist")
        index = PhraseIndex.build(vocabulary)
        recs = []
        for path in sorted(d.glob("*.wav")):
            text = expected_text(path)
            answer = None
            if text in YES_FORMS:
                answer = True
            elif text in NO_FORMS:
                answer = False
            recs.append(Recording(path, text, index.parse(text) if text else {}, answer,
                                  is_oov(path)))
        if not recs:
            raise BadInputError(f"{d}: no .wav recordings in the folder")
        return cls(recs, d)

    def _pick(self, found: list[Recording], what: str, rng: np.random.Generator | None) -> Path:
        if not found:
            raise BadInputError(f"{self.directory}: no recording of {what}")
        if rng is None or len(found) == 1:
            return found[0].path
        return found[int(rng.integers(len(found)))].path

    def _requests_naming(self, truth: Mapping[str, str]
                         ) -> tuple[dict[str, str], list[Recording]]:
        """`truth`'s slot values (SLOTS order) and the request sentences naming exactly them."""
        want = {s: truth[s] for s in SLOTS if s in truth}
        return want, [r for r in self.recordings if not r.oov and dict(r.slots) == want]

    def request(self, truth: Mapping[str, str], rng: np.random.Generator | None = None) -> Path:
        """A request sentence naming all of `truth`'s slots (item, room, person)."""
        want, found = self._requests_naming(truth)
        return self._pick(found, "the request " + ", ".join(f"{k}={v}" for k, v in want.items()),
                          rng)

    def has_request(self, truth: Mapping[str, str]) -> bool:
        """Whether the folder holds a request sentence naming exactly `truth`'s slots."""
        return bool(self._requests_naming(truth)[1])

    def recorded_requests(self) -> set[tuple[str, ...]]:
        """The (item, room, person) of every request sentence naming exactly all SLOTS.

        ``r in recorded_requests()`` is ``has_request(dict(zip(SLOTS, r)))`` for a full request,
        built once for the folder instead of scanning every recording per request.
        """
        return {tuple(r.slots[s] for s in SLOTS) for r in self.recordings
                if not r.oov and r.slots.keys() == set(SLOTS)}

    def value(self, slot: str, value: str, rng: np.random.Generator | None = None) -> Path:
        """A recording naming only this slot value ("coke.wav", "office two.wav")."""
        found = [r for r in self.recordings
                 if not r.oov and dict(r.slots) == {slot: value} and r.answer is None]
        return self._pick(found, f"{slot}={value}", rng)

    def yes_no(self, yes: bool, rng: np.random.Generator | None = None) -> Path:
        """A yes or a no recording."""
        found = [r for r in self.recordings if r.answer is yes and not r.slots]
        return self._pick(found, "yes" if yes else "no", rng)

    def oov(self, rng: np.random.Generator | None = None) -> Path:
        """An unrelated-speech recording."""
        return self._pick([r for r in self.recordings if r.oov], "oov_* speech", rng)

    def answer(self, expect: Expectation, truth: Mapping[str, str],
               rng: np.random.Generator | None = None) -> Path:
        """What a person whose true request is `truth` says to the question `expect`.

        REQUEST -> the request sentence; ASK_SLOT -> the slot's true value; CONFIRM -> yes when
        the confirmed value is the true one, else no.

        Raises:
            BadInputError: The folder lacks that recording (the message names it).
        """
        if expect.kind is PromptKind.REQUEST:
            return self.request(truth, rng)
        if expect.slot is None or expect.slot not in truth:
            raise BadInputError(f"cannot answer {expect.kind.value} about {expect.slot!r}")
        if expect.kind is PromptKind.ASK_SLOT:
            return self.value(expect.slot, truth[expect.slot], rng)
        return self.yes_no(truth[expect.slot] == expect.value, rng)

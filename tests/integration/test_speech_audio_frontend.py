"""The audio front end on real pocketsphinx with espeak-ng clips: recordings, noise, bad audio."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from speech.audio import read_wav
from speech.frontend import AudioFrontend
from speech.protocols import Audio, Expectation, ObservationKind, PromptKind
from speech.recordings import RecordingSet, synthesise_recordings
from tests.fixtures.audio import (
    HAVE_ESPEAK,
    VOCAB,
    Speaker,
    long_noise_wav,
    noisy,
    write_raw_wav,
)

pytestmark = pytest.mark.skipif(not HAVE_ESPEAK, reason="espeak-ng not installed")
REQUEST = Expectation(PromptKind.REQUEST)
TRUTH = {"item": "coke", "room": "room2", "person": "bob"}


@pytest.fixture(scope="module")
def frontend() -> AudioFrontend:
    from speech.pocketsphinx_backend import PocketsphinxRecognizer

    return AudioFrontend(PocketsphinxRecognizer(VOCAB))


@pytest.fixture(scope="module")
def speaker(tmp_path_factory: pytest.TempPathFactory) -> Speaker:
    return Speaker(tmp_path_factory.mktemp("frontend_clips"))


@pytest.fixture(scope="module")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> RecordingSet:
    d = tmp_path_factory.mktemp("recordings")
    synthesise_recordings(d, VOCAB, voices=("en-us", "en-us+f3"),
                          requests=[("coke", "room2", "bob"), ("soda", "room5", "john")])
    return RecordingSet.load(d, VOCAB)


def test_a_simulated_person_answers_every_question(frontend: AudioFrontend,
                                                   recordings: RecordingSet) -> None:
    rng = np.random.default_rng(3)
    questions = [
        (REQUEST, ObservationKind.VALUES, TRUTH),
        (Expectation(PromptKind.ASK_SLOT, "item"), ObservationKind.VALUES, {"item": "coke"}),
        (Expectation(PromptKind.ASK_SLOT, "room"), ObservationKind.VALUES, {"room": "room2"}),
        (Expectation(PromptKind.ASK_SLOT, "person"), ObservationKind.VALUES, {"person": "bob"}),
        (Expectation(PromptKind.CONFIRM, "item", "coke"), ObservationKind.YES, {}),
        (Expectation(PromptKind.CONFIRM, "room", "room5"), ObservationKind.NO, {}),
    ]
    right = 0
    for expect, kind, slots in questions:
        for _ in range(2):
            r = frontend.recognize(recordings.answer(expect, TRUTH, rng), expect)
            assert r.error is None and r.backend == "pocketsphinx"
            assert r.latency_s >= 0.25  # the VAD hangover is part of the latency
            assert r.observation.kind in (kind, ObservationKind.UNKNOWN)  # never a wrong value
            right += r.observation.kind is kind and dict(r.observation.slots) == slots
    assert right >= 10  # of 12 (espeak-ng voices are far from the acoustic model's speakers)


def test_the_first_utterance_scores_as_one_decoded_later(recordings: RecordingSet) -> None:
    """The recogniser's first utterance starts from the model's default cepstral mean; it is
    decoded again from the mean it updated, so a clean request is not scored as a doubtful
    one (the f3 voice's "a coke for bob to room two": 0.86 decoded once, 0.95 decoded again)."""
    from speech.pocketsphinx_backend import PocketsphinxRecognizer

    before = [r.path for r in recordings.recordings if not r.oov][:3]
    for truth in (TRUTH, {"item": "soda", "room": "room5", "person": "john"}):
        for clip in [r.path for r in recordings.recordings
                     if not r.oov and dict(r.slots) == truth]:
            first = AudioFrontend(PocketsphinxRecognizer(VOCAB)).recognize(clip, REQUEST)
            assert dict(first.observation.slots) == truth
            later = []
            for other in before:
                fe = AudioFrontend(PocketsphinxRecognizer(VOCAB))
                fe.recognize(other, REQUEST)
                later.append(fe.recognize(clip, REQUEST).observation.confidence)
            assert first.observation.confidence >= min(later) - 0.03, (clip.name, later)


def test_oov_recordings_are_mostly_rejected(frontend: AudioFrontend,
                                            recordings: RecordingSet) -> None:
    oov = [r for r in recordings.recordings if r.oov]
    unknown = sum(frontend.recognize(r.path, REQUEST).observation.kind is ObservationKind.UNKNOWN
                  for r in oov)
    assert unknown >= len(oov) * 0.6


@pytest.mark.parametrize("phone_loop", [False, True], ids=["grammar-score", "phone-loop"])
def test_both_rejection_statistics_reject_words_outside_a_slot_grammar(
        phone_loop: bool, speaker: Speaker, recordings: RecordingSet) -> None:
    from speech.pocketsphinx_backend import PocketsphinxRecognizer, PocketsphinxSettings

    fe = AudioFrontend(PocketsphinxRecognizer(VOCAB, PocketsphinxSettings(phone_loop=phone_loop)))
    ask_item = Expectation(PromptKind.ASK_SLOT, "item")
    outside = ["banana", "kitchen", "tomorrow", "printer", "alice", "seven"]
    rejected = sum(fe.recognize(speaker.audio(w), ask_item).observation.kind
                   is ObservationKind.UNKNOWN for w in outside)
    assert rejected >= 4, f"{rejected} of {len(outside)} words outside the item grammar rejected"
    heard = fe.recognize(speaker.audio("coffee"), ask_item).observation
    assert heard.kind is ObservationKind.VALUES and dict(heard.slots) == {"item": "coffee"}
    assert 0.5 <= heard.confidence <= 1.0


def test_noise_and_padding(frontend: AudioFrontend, speaker: Speaker) -> None:
    clean = speaker.audio("a soda for john to room five")
    pad = np.zeros(16000, np.int16)
    padded = Audio(np.concatenate([pad, clean.samples, pad]), clean.sample_rate)
    expected = {"item": "soda", "room": "room5", "person": "john"}
    for audio in (padded, noisy(padded, 20.0, np.random.default_rng(0))):
        r = frontend.recognize(audio, REQUEST)
        assert dict(r.observation.slots) == expected, r


def test_8khz_stereo_speech_is_converted(frontend: AudioFrontend, speaker: Speaker,
                                         tmp_path: Path) -> None:
    from scipy.signal import resample_poly

    a = speaker.audio("office four")
    low = resample_poly(a.samples.astype(np.float64), 1, 2)
    stereo = np.clip(np.stack([low, low * 0.8], axis=1), -32768, 32767).astype(np.int16)
    p = write_raw_wav(tmp_path / "office four.wav", stereo, 8000, channels=2)
    assert read_wav(p).sample_rate == 16000
    r = frontend.recognize(p, Expectation(PromptKind.ASK_SLOT, "room"))
    assert r.error is None
    assert r.observation.kind in (ObservationKind.VALUES, ObservationKind.UNKNOWN)
    if r.observation.kind is ObservationKind.VALUES:
        assert dict(r.observation.slots) == {"room": "room4"}


def test_bad_audio_is_a_per_turn_error(frontend: AudioFrontend, speaker: Speaker,
                                       tmp_path: Path) -> None:
    empty = tmp_path / "empty.wav"
    empty.write_bytes(b"")
    not_wav = tmp_path / "notes.wav"
    not_wav.write_text("this is a text file")
    mp3ish = tmp_path / "song.wav"
    mp3ish.write_bytes(b"ID3\x03\x00" + bytes(200))
    good = speaker.wav("coke")
    truncated = tmp_path / "truncated.wav"
    truncated.write_bytes(good.read_bytes()[: len(good.read_bytes()) // 3])
    for path, words in ((empty, "empty"), (not_wav, "not a WAV"), (mp3ish, "not a WAV"),
                        (truncated, "truncated"), (tmp_path / "missing.wav", "cannot read")):
        r = frontend.recognize(path, REQUEST)
        assert r.observation.kind is ObservationKind.UNKNOWN
        assert r.error is not None and words in r.error and "\n" not in r.error


def test_silence_is_unknown_without_error(frontend: AudioFrontend, tmp_path: Path) -> None:
    p = write_raw_wav(tmp_path / "silence.wav", np.zeros(16000 * 3, np.int16), 16000)
    r = frontend.recognize(p, REQUEST)
    assert r.observation.kind is ObservationKind.UNKNOWN and r.error is None


def test_ten_minutes_of_noise_is_bounded(frontend: AudioFrontend, tmp_path: Path) -> None:
    p = long_noise_wav(tmp_path / "noise.wav", 600.0, np.random.default_rng(7))
    r = frontend.recognize(p, REQUEST)
    assert r.observation.kind is ObservationKind.UNKNOWN
    assert r.audio_s <= 60.0  # only the first minute is read, at most 20 s decoded
    # Noise that switches on mid-file looks like speech that never stops: it is cut.
    rng = np.random.default_rng(8)
    burst = np.concatenate([np.zeros(16000, np.int16),
                            np.clip(rng.normal(0, 6000, 16000 * 40), -32768, 32767)
                            .astype(np.int16)])
    r = frontend.recognize(Audio(burst, 16000), REQUEST)
    assert r.audio_s <= 21.0
    assert r.error is None


def test_a_clip_decodes_the_same_fed_whole_or_in_odd_chunks(recordings: RecordingSet) -> None:
    """The dither is seeded per utterance and carries half samples over, so the chunking of
    the audio (a file, a microphone's blocks) changes nothing."""
    from speech.pocketsphinx_backend import PocketsphinxRecognizer

    clip = next(r.path for r in recordings.recordings if dict(r.slots) == TRUTH)
    pcm = read_wav(clip).samples.tobytes()
    results = []
    for size in (len(pcm), 3201, 1001):
        recognizer = PocketsphinxRecognizer(VOCAB)
        for _ in range(2):  # the second decode starts from the mean the first left
            stream = recognizer.stream(REQUEST)
            for i in range(0, len(pcm), size):
                stream.feed(pcm[i:i + size])
            rec = stream.finish()
        results.append((rec.text, rec.observation.confidence, rec.snr_db))
    assert results[0][0] and results[1:] == results[:1] * 2


def test_noise_lowers_the_confidence_and_clean_speech_keeps_it(recordings: RecordingSet
                                                               ) -> None:
    """The grammar score hardly sees white noise; the level over the noise floor does."""
    from speech.pocketsphinx_backend import PocketsphinxRecognizer, PocketsphinxSettings

    clip = read_wav(next(r.path for r in recordings.recordings if dict(r.slots) == TRUTH))
    noisy_clip = noisy(clip, 10.0, np.random.default_rng(0))
    got = {}
    for weight in (0.0, 0.1):
        fe = AudioFrontend(PocketsphinxRecognizer(VOCAB, PocketsphinxSettings(
            noise_weight=weight)))
        got[weight] = [fe.recognize(a, REQUEST) for a in (clip, noisy_clip, clip, noisy_clip)]
    clean, noisy_rec = got[0.1][2], got[0.1][3]
    assert clean.snr_db is not None and clean.snr_db > 40  # the dither's floor, -66 dBFS
    assert noisy_rec.snr_db is not None and 12 < noisy_rec.snr_db < 20
    assert clean.observation.confidence == got[0.0][2].observation.confidence
    assert noisy_rec.observation.confidence < got[0.0][3].observation.confidence - 0.05

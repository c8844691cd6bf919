import numpy as np

from speech.vad import EnergyVad, VadSettings, find_utterance, frame_energy_db, level_snr_db

RATE = 16000


def clip(parts: list[tuple[float, float]], seed: int = 0, noise: float = 30.0) -> np.ndarray:
    """(seconds, amplitude) pieces of a 300 Hz tone over faint noise."""
    rng = np.random.default_rng(seed)
    out = []
    for seconds, amp in parts:
        n = int(seconds * RATE)
        t = np.arange(n) / RATE
        out.append(amp * np.sin(2 * np.pi * 300 * t) + rng.normal(0, noise, n))
    return np.clip(np.concatenate(out), -32768, 32767).astype(np.int16)


def test_finds_start_and_end_after_a_short_hangover() -> None:
    x = clip([(0.5, 0), (1.0, 8000), (1.0, 0)])
    u = find_utterance(x, RATE)
    assert u is not None and not u.cut
    s = VadSettings()
    assert abs(u.start / RATE - (0.5 - s.pre_roll_s)) < 0.06
    assert abs(u.end / RATE - 1.5) < 0.03
    assert abs((u.detected - u.end) / RATE - s.hangover_s) < 0.02


def test_short_pause_inside_speech_does_not_end_it() -> None:
    x = clip([(0.3, 0), (0.5, 8000), (0.15, 0), (0.5, 8000), (0.6, 0)])
    u = find_utterance(x, RATE)
    assert u is not None
    assert abs(u.end / RATE - 1.45) < 0.03


def test_silence_and_steady_noise_hold_no_speech() -> None:
    assert find_utterance(np.zeros(RATE, np.int16), RATE) is None
    rng = np.random.default_rng(1)
    noise = np.clip(rng.normal(0, 3000, RATE * 5), -32768, 32767).astype(np.int16)
    assert find_utterance(noise, RATE) is None
    assert find_utterance(np.zeros(10, np.int16), RATE) is None


def test_clicks_are_not_speech() -> None:
    x = clip([(0.5, 0), (0.02, 10000), (0.5, 0)])
    assert find_utterance(x, RATE) is None


def test_endless_speech_is_cut() -> None:
    s = VadSettings(max_utterance_s=1.0)
    u = find_utterance(clip([(0.2, 0), (3.0, 8000)]), RATE, s)
    assert u is not None and u.cut
    assert (u.end - u.start) / RATE < 1.3


def test_speech_to_the_end_of_the_clip() -> None:
    u = find_utterance(clip([(0.3, 0), (0.8, 8000)]), RATE)
    assert u is not None and u.cut
    assert abs(u.end / RATE - 1.1) < 0.03


def test_streaming_detector_tracks_the_floor() -> None:
    energy = frame_energy_db(clip([(0.5, 0), (0.6, 8000), (0.5, 0)]), RATE)
    vad = EnergyVad()
    events = [(i, e) for i, x in enumerate(energy) if (e := vad.push(float(x)))]
    assert [e for _, e in events] == ["start", "end"]
    assert abs(events[0][0] * 0.01 - 0.5) < 0.1
    assert abs(events[1][0] * 0.01 - (1.1 + VadSettings().hangover_s)) < 0.05


def test_level_over_the_noise_floor_reads_the_snr_of_speech_with_pauses() -> None:
    rng = np.random.default_rng(0)
    rate = 16000
    t = np.arange(rate) / rate
    burst = np.where((t % 0.5) < 0.3, 8000 * np.sin(2 * np.pi * 220 * t), 0.0)  # 30 % pauses
    for noise_rms, expect in ((8000 / np.sqrt(2) / 10 ** (20 / 20), 20),
                              (8000 / np.sqrt(2) / 10 ** (10 / 20), 10)):
        pcm = np.clip(burst + rng.normal(0, noise_rms, t.size), -32768, 32767).astype(np.int16)
        assert abs(level_snr_db(pcm, rate) - expect) < 2.5
    assert level_snr_db(np.zeros(0, dtype=np.int16), rate) == 0.0

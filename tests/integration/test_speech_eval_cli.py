"""`krr-assistant speech-eval`: making a recordings folder and scoring it, through main()."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from assistant.cli import main
from speech.audio import read_wav
from tests.fixtures.audio import HAVE_ESPEAK

pytestmark = pytest.mark.skipif(not HAVE_ESPEAK, reason="espeak-ng not installed")


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("speech_eval") / "recs"
    state = tmp_path_factory.mktemp("state")
    assert main(["speech-eval", str(d), "--make-recordings", "--voices", "en-us",
                 "--state-dir", str(state)]) == 0
    return d


def test_make_recordings_writes_the_layout(folder: Path) -> None:
    names = {p.name for p in folder.glob("*.wav")}
    assert "a coke for bob to room two.wav" in names
    assert {"coke.wav", "room two.wav", "bob.wav", "yes.wav", "no.wav"} <= names
    assert any(n.startswith("oov_") for n in names)


def test_scores_a_folder_with_pocketsphinx(folder: Path, tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    small = tmp_path / "small"
    small.mkdir()
    for name in ("a coke for bob to room two.wav", "a soda for john to room five.wav",
                 "coffee.wav", "room three.wav", "john.wav", "yes.wav", "no.wav",
                 "oov_weather.wav", "oov_joke.wav"):
        shutil.copy(folder / name, small / name)
    out = tmp_path / "report.json"
    assert main(["speech-eval", str(small), "--asr", "pocketsphinx", "--json", "--out", str(out),
                 "--state-dir", str(tmp_path / "state")]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data == json.loads(out.read_text())
    assert data["files"] == 9 and data["oov_files"] == 2 and data["asr"] == "pocketsphinx"
    for key in ("transcription_accuracy", "wer", "slot_accuracy", "oov_rejection", "rtf",
                "latency_mean_s", "latency_p95_s"):
        assert data[key] is not None and data[key] >= 0.0
    assert data["slot_accuracy"] >= 0.7
    assert data["latency_mean_s"] >= 0.25
    assert {r["file"] for r in data["rows"]} == {p.name for p in small.glob("*.wav")}
    # per slot said in an opening: the belief's top value after it, beside the 1-best
    assert data["opening_slots"] == {"item": 2, "room": 2, "person": 2, "all": 6}
    for key in ("belief_top_accuracy", "opening_slot_accuracy"):
        assert set(data[key]) == {"item", "room", "person", "all"}
        assert all(0.0 <= x <= 1.0 for x in data[key].values())
    assert data["belief_top_accuracy"]["all"] >= 0.8
    assert data["belief_channel"].startswith("default (measured on")


def test_text_mode_and_table(folder: Path, tmp_path: Path,
                             capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["speech-eval", str(folder), "--asr", "text",
                 "--state-dir", str(tmp_path / "state")]) == 0
    table = capsys.readouterr().out
    assert "| slot accuracy | " in table and "100.0%" in table
    assert "| opening all: 1-best / belief top | " in table


def test_the_belief_channel_can_be_chosen(folder: Path, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["speech-eval", str(folder), "--asr", "text", "--json", "--calibration",
                 "assumed", "--state-dir", str(tmp_path / "state")]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["belief_channel"].startswith("assumed")
    assert data["opening_slot_accuracy"]["all"] == 1.0
    assert data["belief_top_accuracy"]["all"] == 1.0
    assert main(["speech-eval", str(folder), "--calibration", str(tmp_path / "nope.json"),
                 "--state-dir", str(tmp_path / "state")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nope.json" in err[0]


def test_bad_folder_is_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["speech-eval", str(tmp_path / "nope"), "--state-dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "does not exist" in err[0]


def test_several_noise_levels_give_one_file_each(tmp_path: Path) -> None:
    from speech.recordings import RecordingSet, synthesise_recordings
    from tests.fixtures.audio import VOCAB

    d = tmp_path / "mixed"
    files = synthesise_recordings(d, VOCAB, noise_snr_db=(20.0, 5.0), oov=False,
                                  rng=np.random.default_rng(0),
                                  requests=[("coke", "room2", "bob")])
    names = {p.name for p in files}
    assert {"coke__snr20.wav", "coke__snr5.wav", "yes__snr20.wav"} <= names
    assert len(files) == 2 * len({n.split("__")[0] for n in names})
    quiet, loud = (read_wav(d / f"coke__snr{x}.wav").samples.astype(float) for x in (20, 5))
    assert np.std(loud) > np.std(quiet)  # the same speech under more noise
    texts = {r.text for r in RecordingSet.load(d, VOCAB).recordings}
    assert "coke" in texts and not any("snr" in t for t in texts)


@pytest.mark.parametrize("snr", ["ten", "20,20", "5,nan"])
def test_bad_noise_levels_are_exit_2(snr: str, tmp_path: Path,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["speech-eval", str(tmp_path / "r"), "--make-recordings", "--noise-snr", snr,
                 "--state-dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--noise-snr" in err[0]


def test_a_calibration_round_trips_with_its_confusion_counts(
        folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from assistant.dialog.calibrated import params_from
    from speech.calibration import load

    path = tmp_path / "text.json"
    assert main(["speech-eval", str(folder), "--asr", "text", "--calibrate", str(path),
                 "--state-dir", str(tmp_path / "state")]) == 0
    out = capsys.readouterr().out
    assert "confusion smoothing, leave-one-out:" in out and "(chosen)" in out
    cal = load(path)
    assert json.loads(path.read_text()) == cal.to_json()
    room = cal.cell("request", "room")
    heard = sum(n for row in room.confusion.values() for ns in row.values() for n in ns)
    assert heard == room.counts["right"] + room.counts["other"] > 0
    params = params_from(cal)
    assert {c.slot for c in params.confusion} == {"item", "room", "person"}

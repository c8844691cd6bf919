import pytest

from bus.errors import ConfigError
from speech.backends import make_recognizer, make_synthesizer
from speech.protocols import Recognizer, Synthesizer
from tests.fixtures.audio import VOCAB


def test_make_by_name(monkeypatch: pytest.MonkeyPatch, tmp_path) -> None:  # type: ignore[no-untyped-def]
    assert make_recognizer("text", VOCAB).name == "text"
    monkeypatch.delenv("VOSK_MODEL_PATH", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))
    auto = make_recognizer("auto", VOCAB)  # no vosk model anywhere -> pocketsphinx
    assert isinstance(auto, Recognizer) and auto.name == "pocketsphinx"
    none = make_synthesizer("none")
    assert isinstance(none, Synthesizer) and none.name == "none"
    with pytest.raises(ConfigError, match="unknown recogniser 'whisper'"):
        make_recognizer("whisper", VOCAB)
    with pytest.raises(ConfigError, match="unknown synthesiser"):
        make_synthesizer("festival")

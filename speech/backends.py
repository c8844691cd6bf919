"""Making a recogniser or synthesiser by name (`--asr`, `--tts`), the way the command line does.

The audio back ends are imported only when chosen: each wraps an optional native library, and a
user typing requests should not pay for (or need) a speech model.
"""

from __future__ import annotations

import importlib
import os
from pathlib import Path

from bus.errors import BackendUnavailableError, ConfigError
from speech.protocols import Recognizer, Synthesizer, Vocabulary
from speech.text_recognizer import TextRecognizer

ASR_CHOICES: tuple[str, ...] = ("auto", "pocketsphinx", "vosk", "text")
TTS_CHOICES: tuple[str, ...] = ("pyttsx3", "none")


def vosk_model_path(explicit: Path | str | None = None) -> Path | None:
    """The vosk model to use: `--vosk-model`, else $VOSK_MODEL_PATH, else vosk's usual folders.

    Only an existing folder is returned; nothing is ever downloaded.
    """
    if explicit:
        return Path(explicit)
    env = os.environ.get("VOSK_MODEL_PATH")
    if env:
        return Path(env)
    for base in (Path.home() / ".cache" / "vosk", Path("/usr/share/vosk"),
                 Path.home() / "AppData" / "Local" / "vosk"):
        if base.is_dir():
            models = sorted(p for p in base.iterdir()
                            if p.is_dir() and p.name.startswith("vosk-model"))
            if models:
                return models[0]
    return None


def make_recognizer(name: str, vocabulary: Vocabulary,
                    vosk_model: Path | str | None = None) -> Recognizer:
    """Build the recogniser `--asr NAME` means.

    Args:
        name: "auto" (vosk if a model is configured or found, else pocketsphinx), "pocketsphinx",
            "vosk" or "text".
        vocabulary: The knowledge base's symbols (every grammar is built from them).
        vosk_model: `--vosk-model DIR` (None: $VOSK_MODEL_PATH or vosk's usual folders).

    Raises:
        ConfigError: Unknown name.
        BackendUnavailableError: The back end (or its model) is missing; one line.
    """
    if name == "text":
        return TextRecognizer(vocabulary)
    if name == "auto":
        model = vosk_model_path(vosk_model)
        name = "vosk" if model is not None else "pocketsphinx"
        vosk_model = model
    if name == "pocketsphinx":
        module = _backend("speech.pocketsphinx_backend", "pocketsphinx")
        recognizer: Recognizer = module.PocketsphinxRecognizer(vocabulary)
        return recognizer
    if name == "vosk":
        module = _backend("speech.vosk_backend", "vosk")
        model = vosk_model_path(vosk_model)
        if model is None:
            raise BackendUnavailableError(
                "vosk: no model given (use --vosk-model DIR or VOSK_MODEL_PATH), "
                "or use --asr pocketsphinx or --asr text"
            )
        recognizer = module.VoskRecognizer(vocabulary, model)
        return recognizer
    raise ConfigError(f"unknown recogniser {name!r} (choose from {', '.join(ASR_CHOICES)})")


def make_synthesizer(name: str, voice: str | None = None, rate: int | None = None,
                     player: object | None = None) -> Synthesizer:
    """Build the synthesiser `--tts NAME` means ("pyttsx3" or "none").

    `player` plays what it speaks (a `speech.synthesis.WavPlayer`; None: a player command).

    Raises:
        ConfigError: Unknown name.
        BackendUnavailableError: espeak-ng or pyttsx3 is missing; one line.
    """
    if name == "none":
        from speech.synthesis import SilentSynthesizer

        return SilentSynthesizer()
    if name == "pyttsx3":
        module = _backend("speech.pyttsx3_backend", "pyttsx3")
        synthesizer: Synthesizer = module.Pyttsx3Synthesizer(voice=voice, rate=rate,
                                                                  player=player)
        return synthesizer
    raise ConfigError(f"unknown synthesiser {name!r} (choose from {', '.join(TTS_CHOICES)})")


def _backend(module: str, library: str):  # type: ignore[no-untyped-def]
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise BackendUnavailableError(
            f"{library} is not installed ({exc}); use --asr text"
        ) from None

"""The text "recogniser": typed words to a typed observation (for `chat` and text-mode `run`)."""

from __future__ import annotations

import time

from speech.interpret import interpret
from speech.phrases import PhraseIndex
from speech.protocols import Audio, Expectation, Observation, Recognition, Vocabulary


class TextRecognizer:
    """Recognises typed text under an expectation with the same parser the audio back ends use.

    Unknown words and empty lines give UNKNOWN; anything that is not a string gives UNKNOWN with
    an `error`. It never raises on input.
    """

    name = "text"

    def __init__(self, vocabulary: Vocabulary) -> None:
        """Index the vocabulary's spoken forms.

        Args:
            vocabulary: The knowledge base's items, rooms and persons.
        """
        self.vocabulary = vocabulary
        self.index = PhraseIndex.build(vocabulary)

    def recognize(self, utterance: Audio | str, expect: Expectation) -> Recognition:
        """Interpret one line of text (see `speech.interpret.interpret` for the rules)."""
        start = time.perf_counter()
        if not isinstance(utterance, str):
            kind = type(utterance).__name__
            return Recognition(
                Observation.unknown(), "", self.name,
                decode_s=time.perf_counter() - start,
                error=f"the text recogniser takes a string, not {kind}",
            )
        observation = interpret(utterance, expect, self.index)
        return Recognition(
            observation, utterance.strip(), self.name,
            decode_s=time.perf_counter() - start,
        )

"""Pronunciations for words a recogniser's dictionary lacks: espeak-ng's phonemes as CMU phones.

pocketsphinx decodes with the CMU dictionary (ARPAbet, 39 phones), which has most English first
names but not all (``farid``, ``priya``, ``zainab``, ``aoife``). espeak-ng, which the project
already uses to speak, pronounces any word: ``espeak-ng -q --ipa -v en-us WORD`` prints US-English
IPA, and `ipa_to_arpabet` maps it phone by phone to ARPAbet (stress and length marks dropped,
flaps as D, glottal stops as T, syllabic consonants as AH plus the consonant, a doubled
phone as one). A word whose IPA has a symbol outside the table is named in the error rather
than guessed.
"""

from __future__ import annotations

import unicodedata
from collections.abc import Iterable

from bus.errors import BackendUnavailableError, ConfigError
from speech.espeak import espeak

#: IPA (as espeak-ng writes US English) -> ARPAbet; longest keys are matched first.
IPA_TO_ARPABET: dict[str, str] = {
    # diphthongs and r-coloured vowels
    "aɪ": "AY", "aʊ": "AW", "eɪ": "EY", "oʊ": "OW", "əʊ": "OW", "ɔɪ": "OY", "ɪə": "IY AH",
    "eə": "EH R", "ʊə": "UH R", "ɚ": "ER", "ɝ": "ER", "ɜ": "ER",
    # monophthongs
    "ɑ": "AA", "ɒ": "AA", "a": "AA", "æ": "AE", "ʌ": "AH", "ə": "AH", "ɐ": "AH", "ɔ": "AO",
    "ɛ": "EH", "e": "EH", "ɪ": "IH", "ᵻ": "IH", "i": "IY", "ʊ": "UH", "u": "UW", "o": "OW",
    # consonants
    "tʃ": "CH", "dʒ": "JH", "b": "B", "d": "D", "f": "F", "ɡ": "G", "g": "G", "h": "HH",
    "j": "Y", "k": "K", "x": "K", "l": "L", "ɫ": "L", "m": "M", "n": "N", "ŋ": "NG", "p": "P",
    "ɹ": "R", "r": "R", "s": "S", "ʃ": "SH", "t": "T", "θ": "TH", "ð": "DH", "v": "V",
    "w": "W", "z": "Z", "ʒ": "ZH", "ɾ": "D", "ʔ": "T",
}
_DROPPED = frozenset("ˈˌːˑ.-_ \u0361")  # stress and length marks, ties, separators
_SYLLABIC = "\u0329"  # combining vertical line below: "n̩" is a syllable of its own
_LONGEST = max(len(k) for k in IPA_TO_ARPABET)


def ipa_to_arpabet(ipa: str) -> str:
    """ARPAbet phones (space-separated) for one word's IPA, e.g. ``"zˈeɪnæb"`` -> ``"Z EY N AE B"``.

    Raises:
        ValueError: The IPA has a symbol the table does not know (the message names it).
    """
    text = unicodedata.normalize("NFD", ipa.strip())
    phones: list[str] = []
    i = 0
    while i < len(text):
        ch = text[i]
        if ch in _DROPPED:
            i += 1
            continue
        if ch == _SYLLABIC:  # the consonant before it carries a vowel: "bʌʔn̩" -> B AH AH N
            if phones:
                phones.insert(len(phones) - 1, "AH")
            i += 1
            continue
        for n in range(min(_LONGEST, len(text) - i), 0, -1):
            arpa = IPA_TO_ARPABET.get(text[i:i + n])
            if arpa is not None:
                for phone in arpa.split():
                    if not phones or phones[-1] != phone or _is_vowel(phone):
                        phones.append(phone)
                i += n
                break
        else:
            raise ValueError(f"IPA symbol {ch!r} (U+{ord(ch):04X}) of {ipa!r} has no CMU phone")
    if not phones:
        raise ValueError(f"IPA {ipa!r} has no phones")
    return " ".join(phones)


def _is_vowel(phone: str) -> bool:
    return phone[0] in "AEIOU"


def espeak_ipa(word: str, voice: str = "en-us") -> str:
    """espeak-ng's IPA for one word.

    Raises:
        BackendUnavailableError: espeak-ng is not installed or fails.
    """
    return espeak(["-q", "--ipa", "-v", voice, word], f"{word!r}", timeout=30).strip()


def pronunciations(words: Iterable[str], voice: str = "en-us") -> dict[str, str]:
    """ARPAbet phones from espeak-ng for each word.

    Raises:
        ConfigError: espeak-ng is missing, or some words' phonemes do not map (names them all).
    """
    out: dict[str, str] = {}
    failed: list[str] = []
    todo = sorted(set(words))
    for word in todo:
        try:
            out[word] = ipa_to_arpabet(espeak_ipa(word, voice))
        except BackendUnavailableError as exc:
            raise ConfigError(
                "no pronunciation for " + ", ".join(repr(w) for w in todo)
                + f" (not in the dictionary, and {exc})"
            ) from None
        except ValueError as exc:
            failed.append(f"{word!r} ({exc})")
    if failed:
        raise ConfigError("no pronunciation for " + "; ".join(failed))
    return out

"""espeak-ng's IPA as CMU phones, and names that cannot be spoken (pure functions)."""

from __future__ import annotations

import pytest

from speech.phrases import unspeakable
from speech.pronounce import ipa_to_arpabet
from speech.protocols import Vocabulary


@pytest.mark.parametrize(("ipa", "phones"), [
    ("zˈeɪnæb", "Z EY N AE B"),          # zainab
    ("fˈɑːɹɹɪd", "F AA R IH D"),         # farid: a doubled R is one phone
    ("jˈuːsʌf", "Y UW S AH F"),          # yusuf
    ("ˈiːfə", "IY F AH"),                # aoife
    ("tʃˈɜːtʃ", "CH ER CH"),             # affricates before their parts
    ("dʒˈʌdʒ", "JH AH JH"),
    ("wˈɔːɾɚ", "W AO D ER"),             # a flap is D
    ("bˈʌʔn̩", "B AH T AH N"),            # a syllabic n is a vowel plus N
    ("θˈɪŋ", "TH IH NG"),
])
def test_ipa_maps_to_cmu_phones(ipa: str, phones: str) -> None:
    assert ipa_to_arpabet(ipa) == phones


def test_an_unknown_ipa_symbol_is_named() -> None:
    with pytest.raises(ValueError, match=r"IPA symbol 'ʀ' \(U\+0280\)"):
        ipa_to_arpabet("ʀoz")
    with pytest.raises(ValueError, match="no phones"):
        ipa_to_arpabet("ˈ")


def _vocab(persons: tuple[str, ...], rooms: tuple[str, ...] = ("room1", "room12")
           ) -> Vocabulary:
    return Vocabulary(items=("coke", "tea"), rooms=rooms, persons=persons)


def test_ordinary_names_and_numbered_rooms_can_be_spoken() -> None:
    assert unspeakable(_vocab(("bob", "zainab", "mary_ann", "r2d2", '"Zoë"', '"철수"'))) == ()


@pytest.mark.parametrize(("persons", "says"), [
    (('"?!"',), 'person "?!" cannot be spoken (its name has no letters)'),
    (('"x٣"',), "person \"x٣\" cannot be spoken (word '٣' is not made of letters)"),
    (("no",), "person no cannot be spoken as a value: 'no' is a yes/no word"),
    (("tea",), "person tea cannot be told from item tea (both are said 'tea')"),
    (("room_12",), "person room_12 cannot be told from room room12 (both are said 'room "
                   "twelve')"),
    (("ann", '"Ann"'), "person \"Ann\" cannot be told from person ann"),
])
def test_names_that_cannot_be_spoken_are_named(persons: tuple[str, ...], says: str) -> None:
    problems = unspeakable(_vocab(persons))
    assert problems and says in problems[0]

"""Spoken forms of the knowledge base's symbols, and the one parser from words back to symbols.

Everything speech says or hears about a request goes through this module, so text input, grammars,
recordings and recognisers agree: ``room2`` is spoken "room two" or "office two", ``coke`` is
"coke" (with an optional article), ``bob`` is "bob". Forms are derived from the symbol itself
(underscores become spaces, digits become number words, ``roomN``/``officeN`` get both nouns), so a
person or room added to the knowledge base gets its spoken forms with no code change.

`parse` is used both for typed text and for recogniser hypotheses: it finds the longest spoken
forms of each slot in a normalised word sequence and maps them back to symbols.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from types import MappingProxyType

from speech.protocols import SLOTS, Vocabulary

_ONES = (
    "zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten",
    "eleven", "twelve", "thirteen", "fourteen", "fifteen", "sixteen", "seventeen", "eighteen",
    "nineteen",
)
_TENS = ("", "", "twenty", "thirty", "forty", "fifty", "sixty", "seventy", "eighty", "ninety")

#: Words that say "yes" (one phrase per entry; every word must be in the recognisers' lexicons).
YES_FORMS: tuple[str, ...] = (
    "yes", "yeah", "yep", "sure", "correct", "right", "okay", "yes please", "that is right",
    "that is correct",
)
#: Words that say "no".
NO_FORMS: tuple[str, ...] = (
    "no", "nope", "wrong", "incorrect", "no thanks", "not really", "that is wrong",
)
#: Optional determiners before an item.
ARTICLES: tuple[str, ...] = ("a", "an", "some", "the")
#: Nouns a numbered room may be called by.
ROOM_NOUNS: tuple[str, ...] = ("room", "office")

_ROOM_RE = re.compile(r"^(room|office)_?(\d+)$")
_SPLIT_RE = re.compile(r"(?<=[^\W\d_])(?=\d)|(?<=\d)(?=[^\W\d_])")
_NON_WORD_RE = re.compile(r"[^\w']+")


def number_words(n: int) -> str:
    """Spell a non-negative integer below 1000 ("12" -> "twelve"); larger ones digit by digit."""
    if n < 0:
        raise ValueError(f"number_words takes a non-negative integer, not {n}")
    if n < 20:
        return _ONES[n]
    if n < 100:
        tens, ones = divmod(n, 10)
        return _TENS[tens] + ("" if ones == 0 else " " + _ONES[ones])
    if n < 1000:
        hundreds, rest = divmod(n, 100)
        head = _ONES[hundreds] + " hundred"
        return head if rest == 0 else head + " " + number_words(rest)
    return " ".join(_ONES[int(d)] for d in str(n))


def normalise(text: str) -> str:
    """Lower-case words only: punctuation dropped, "office2" split, digits spelled out."""
    lowered = text.lower().replace("_", " ").replace("-", " ")
    lowered = _SPLIT_RE.sub(" ", lowered)
    words: list[str] = []
    for raw in _NON_WORD_RE.split(lowered):
        word = raw.strip("'")
        if not word:
            continue
        words.append(number_words(int(word)) if word.isascii() and word.isdigit() else word)
    return " ".join(words)


def spoken_forms(slot: str, symbol: str) -> tuple[str, ...]:
    """The ways a person says one symbol of a slot, the first being the one the robot says.

    Args:
        slot: One of `SLOTS`.
        symbol: A knowledge-base symbol such as ``room2``, ``coke`` or ``bob``.

    Returns:
        Normalised phrases, e.g. ``("room two", "office two")`` for ``room2``.
    """
    if slot not in SLOTS:
        raise ValueError(f"unknown slot {slot!r} (known: {', '.join(SLOTS)})")
    match = _ROOM_RE.match(symbol.lower())
    if slot == "room" and match:
        number = number_words(int(match.group(2)))
        first = match.group(1)
        nouns = (first, *(n for n in ROOM_NOUNS if n != first))
        return tuple(f"{noun} {number}" for noun in nouns)
    base = normalise(symbol)
    return (base,) if base else ()


def say(slot: str, symbol: str) -> str:
    """The single spoken form the robot uses for a symbol ("room2" -> "room two")."""
    forms = spoken_forms(slot, symbol)
    return forms[0] if forms else symbol


def item_phrase(item: str) -> str:
    """An item with its article as the robot would say it ("a coke", "an apple")."""
    spoken = say("item", item)
    return ("an " if spoken[:1] in "aeiou" else "a ") + spoken


def request_sentence(item: str | None, room: str | None, person: str | None,
                     template: int = 0, noun: int = 0) -> str:
    """One request sentence naming the given slots ("a coke for bob to office two").

    Args:
        item: Item symbol or None to leave it out.
        room: Room symbol or None.
        person: Person symbol or None.
        template: Which of the sentence forms to use (taken modulo their number).
        noun: Which spoken form of the room to use ("room two", "office two"), modulo.

    Returns:
        A normalised sentence that `parse` maps back to the same slots.
    """
    i = item_phrase(item) if item else ""
    forms = spoken_forms("room", room) if room else ()
    r = forms[noun % len(forms)] if forms else ""
    p = say("person", person) if person else ""
    to_r = f"to {r}" if r else ""
    for_p = f"for {p}" if p else ""
    templates = (
        f"{i} {for_p} {to_r}",
        f"bring {i or 'it'} {to_r} {for_p}",
        f"please deliver {i or 'it'} {for_p} {to_r}",
        f"i would like {i or 'it'} {to_r} {for_p}",
    )
    return " ".join(templates[template % len(templates)].split())


@dataclass(frozen=True, slots=True)
class PhraseIndex:
    """Spoken form -> symbol per slot for one vocabulary, with the longest-match parser."""

    forms: Mapping[str, Mapping[str, str]]
    """slot -> {spoken phrase: symbol}."""
    longest: int
    """Longest phrase length in words (bounds the matcher)."""

    @classmethod
    def build(cls, vocabulary: Vocabulary) -> PhraseIndex:
        """Index every symbol's spoken forms; a phrase claimed by two symbols is ambiguous."""
        forms: dict[str, Mapping[str, str]] = {}
        longest = 1
        for slot in SLOTS:
            table: dict[str, str] = {}
            clashes: set[str] = set()
            for symbol in vocabulary.values(slot):
                for phrase in spoken_forms(slot, symbol):
                    if phrase in table and table[phrase] != symbol:
                        clashes.add(phrase)
                    table[phrase] = symbol
                    longest = max(longest, len(phrase.split()))
            for phrase in clashes:
                del table[phrase]
            forms[slot] = MappingProxyType(table)
        return cls(MappingProxyType(forms), longest)

    def symbols(self, words: str) -> dict[str, list[str]]:
        """Every (slot, symbol) mentioned in normalised text, in order, longest match first."""
        tokens = words.split()
        found: dict[str, list[str]] = {slot: [] for slot in SLOTS}
        i = 0
        while i < len(tokens):
            step = 1
            for n in range(min(self.longest, len(tokens) - i), 0, -1):
                phrase = " ".join(tokens[i:i + n])
                hit = [(s, self.forms[s][phrase]) for s in SLOTS if phrase in self.forms[s]]
                if hit:
                    for slot, symbol in hit:
                        found[slot].append(symbol)
                    step = n
                    break
            i += step
        return found

    def parse(self, text: str) -> dict[str, str]:
        """Slot -> symbol for each slot named exactly once (contradicting mentions are dropped)."""
        found = self.symbols(normalise(text))
        return {slot: vals[0] for slot, vals in found.items() if len(set(vals)) == 1}


def contains_phrase(text: str, phrases: Iterable[str]) -> bool:
    """Whether normalised `text` contains any of the phrases as whole words."""
    padded = f" {normalise(text)} "
    return any(f" {p} " in padded for p in phrases)


def yes_no(text: str) -> bool | None:
    """True for a yes form, False for a no form, None for neither or both."""
    said_yes = contains_phrase(text, YES_FORMS)
    said_no = contains_phrase(text, NO_FORMS)
    if said_yes == said_no:
        return None
    return said_yes


#: Words the grammars use around values; a value spoken as one of them could not be told apart.
_FRAME_WORDS = frozenset(w for p in (*YES_FORMS, *NO_FORMS) for w in p.split()) | {"please"}


def unspeakable(vocabulary: Vocabulary) -> tuple[str, ...]:
    """Why some symbols of a vocabulary cannot be spoken: one line per problem, () when none.

    A symbol cannot be spoken when its spoken form is empty or has a word that is not made of
    letters, when it is said like another symbol (the parser could not tell them apart), or
    when it is a yes/no word. Whether a recogniser knows the words is its own check at
    start-up (pocketsphinx pronounces English-looking ones, `speech.pronounce`; a vosk model
    has its lexicon), so a Korean model can still hear Korean names.
    """
    problems: list[str] = []
    said_by: dict[str, tuple[str, str]] = {}
    for slot in SLOTS:
        for symbol in vocabulary.values(slot):
            forms = spoken_forms(slot, symbol)
            if not forms:
                problems.append(f"{slot} {symbol} cannot be spoken (its name has no letters)")
                continue
            bad = [w for f in forms for w in f.split() if not w.replace("'", "").isalpha()]
            if bad:
                problems.append(f"{slot} {symbol} cannot be spoken (word {bad[0]!r} is not "
                                "made of letters)")
                continue
            if forms[0] in _FRAME_WORDS:
                problems.append(f"{slot} {symbol} cannot be spoken as a value: "
                                f"{forms[0]!r} is a yes/no word")
                continue
            for form in forms:
                other = said_by.setdefault(form, (slot, symbol))
                if other != (slot, symbol):
                    problems.append(f"{slot} {symbol} cannot be told from {other[0]} {other[1]} "
                                    f"(both are said {form!r})")
                    break
    return tuple(problems)

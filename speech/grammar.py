"""Per-question grammars from the vocabulary: phrase lists (vosk) and JSGF text (pocketsphinx).

The grammar of a question is what a person may sensibly answer to it:

* REQUEST ("How can I help you?"): request sentences naming any non-empty subset of item, room
  and person, in the forms of `speech.phrases.request_sentence` and a JSGF that generalises them;
* ASK_SLOT ("Which item is it?"): one value of that slot, optionally wrapped ("a coke please"),
  or, while the vocabulary has at most `WHOLE_ANSWER_MAX_REQUESTS` requests, a request
  sentence of the REQUEST grammar naming at least two slots: a person asked one slot often
  answers with the whole request ("a coke for bob to office two"), and every slot it names is
  heard. In a larger vocabulary the whole requests are left out: that many more paths in the
  search lower pocketsphinx's score of a bare answer below its rejection threshold
  (docs/calibration.md). A lone value of another slot is always left out: beside the asked
  slot's own values it is easily misheard for them (a Korean model heard the name 영희 as the
  item 우유);
* CONFIRM ("Should I deliver a coke?"): yes or no forms, optionally followed by a value of the slot
  (the confirmed one or a correction).

Both renderings are built from the same vocabulary, so a new person or room in the knowledge base
reaches every grammar with no code change.
"""

from __future__ import annotations

import functools
import itertools
from dataclasses import dataclass

from speech.phrases import (
    ARTICLES,
    NO_FORMS,
    YES_FORMS,
    item_phrase,
    request_sentence,
    spoken_forms,
)
from speech.protocols import SLOTS, Expectation, PromptKind, Vocabulary

#: Words a request may open with (every word must be in the recognisers' lexicons).
REQUEST_LEADS: tuple[str, ...] = (
    "bring", "deliver", "please bring", "please deliver", "i want", "i would like", "i need",
    "can you bring", "could you bring",
)
#: How a slot answer may be wrapped, per slot: (before, after) optional words.
_SLOT_BEFORE = {
    "item": ("i want", "i would like", "it is"),
    "room": ("to", "it is", "to the", "deliver to"),
    "person": ("for", "it is for", "it is"),
}
_AFTER = ("please",)


WHOLE_ANSWER_MAX_REQUESTS = 1000
"""Above this many requests (items x rooms x persons) a slot question's grammar takes bare
answers only. The office has far fewer; the 50-person building has 7,500, where whole-request
answers cost bare answers their acceptance."""


def takes_whole_answers(vocabulary: Vocabulary) -> bool:
    """True when a slot question's grammar also takes whole requests (see the module doc)."""
    n = len(vocabulary.items) * len(vocabulary.rooms) * len(vocabulary.persons)
    return n <= WHOLE_ANSWER_MAX_REQUESTS


@dataclass(frozen=True, slots=True)
class Grammar:
    """One question's grammar in the renderings the back ends need."""

    expectation: Expectation
    phrases: tuple[str, ...]
    """Every accepted sentence, normalised (vosk's phrase list; snapping target)."""
    jsgf: str
    """The same language as a JSGF grammar (public rule ``<utterance>``)."""
    words: frozenset[str]
    """Every word the grammar uses (checked against each back end's lexicon)."""


def _alts(options: list[str] | tuple[str, ...]) -> str:
    uniq = list(dict.fromkeys(o for o in options if o))
    return "(" + " | ".join(uniq) + ")"


def _slot_forms(vocabulary: Vocabulary, slot: str) -> list[str]:
    return [f for v in vocabulary.values(slot) for f in spoken_forms(slot, v)]


@functools.lru_cache(maxsize=8)
def _request_sentences(vocabulary: Vocabulary, least: int) -> tuple[str, ...]:
    """Request sentences naming at least `least` slots (cached: a building has 75,000)."""
    out: list[str] = []
    items = [None, *vocabulary.items]
    rooms = [None, *vocabulary.rooms]
    persons = [None, *vocabulary.persons]
    for item, room, person in itertools.product(items, rooms, persons):
        if sum(x is not None for x in (item, room, person)) < least:
            continue
        for template in range(4):
            out.append(request_sentence(item, room, person, template))
            if room is not None:  # the other room noun ("office two" and "room two")
                out.append(request_sentence(item, room, person, template, noun=1))
    return tuple(dict.fromkeys(out))


def _request_phrases(vocabulary: Vocabulary) -> list[str]:
    out = list(_request_sentences(vocabulary, 1))
    # A bare value is a (partial) request too: "coke", "office two", "bob".
    for slot in SLOTS:
        out.extend(_slot_forms(vocabulary, slot))
    return list(dict.fromkeys(out))


def _slot_phrases(vocabulary: Vocabulary, slot: str) -> list[str]:
    out: list[str] = []
    for value in vocabulary.values(slot):
        forms = list(spoken_forms(slot, value))
        if slot == "item":
            forms.append(item_phrase(value))
        out.extend(forms)
        out.extend(f"{before} {form}" for before in _SLOT_BEFORE[slot] for form in forms)
        out.append(f"{forms[0]} please")
    return list(dict.fromkeys(out))


def _confirm_phrases(vocabulary: Vocabulary, slot: str) -> list[str]:
    answers = [*YES_FORMS, *NO_FORMS]
    values = _slot_forms(vocabulary, slot)
    out = list(answers)
    out.extend(values)
    out.extend(f"{a} {v}" for a in ("yes", "no") for v in values)
    return list(dict.fromkeys(out))


def _jsgf(expect: Expectation, vocabulary: Vocabulary) -> str:
    # Callers have checked that ASK_SLOT / CONFIRM carry a known slot.
    rules = {
        "item": _alts(_slot_forms(vocabulary, "item")),
        "room": _alts(_slot_forms(vocabulary, "room")),
        "person": _alts(_slot_forms(vocabulary, "person")),
        "art": _alts(ARTICLES),
    }
    lines = ["#JSGF V1.0;", "grammar question;"]
    lines += [f"<{name}> = {body};" for name, body in rules.items()]
    if expect.kind in (PromptKind.REQUEST, PromptKind.ASK_SLOT):
        lines += [
            f"<lead> = {_alts(REQUEST_LEADS)};",
            "<itemp> = [<art>] <item>;",
            "<forp> = for <person>;",
            "<top> = to [the] <room>;",
            "<tail> = (<forp> [<top>]) | (<top> [<forp>]);",
        ]
    if expect.kind is PromptKind.REQUEST:
        lines += [
            "<what> = (<itemp> [<tail>]) | ([it] <tail>);",
            "public <utterance> = [<lead>] <what> [please];",
        ]
    elif expect.kind is PromptKind.ASK_SLOT and expect.slot is not None:
        before = _alts(_SLOT_BEFORE[expect.slot])
        body = "[<art>] <item>" if expect.slot == "item" else f"<{expect.slot}>"
        lines += [
            f"<answer> = [{before}] {body} [please];",
            "<both> = (<forp> <top>) | (<top> <forp>);",
            "<whole> = [<lead>] ((<itemp> <tail>) | ([it] <both>)) [please];",
            "public <utterance> = <answer> | <whole>;" if takes_whole_answers(vocabulary)
            else "public <utterance> = <answer>;",
        ]
    else:
        body = "[<art>] <item>" if expect.slot == "item" else f"<{expect.slot}>"
        lines += [
            f"<yes> = {_alts(YES_FORMS)};",
            f"<no> = {_alts(NO_FORMS)};",
            f"public <utterance> = ((<yes> | <no>) [{body}]) | ({body});",
        ]
    return "\n".join(lines) + "\n"


def build_grammar(expect: Expectation, vocabulary: Vocabulary) -> Grammar:
    """Build the grammar of one question.

    Args:
        expect: What the robot just asked.
        vocabulary: The knowledge base's items, rooms and persons.

    Returns:
        The phrase list, JSGF and word set of the question.

    Raises:
        ValueError: An ASK_SLOT or CONFIRM expectation without a known slot.
    """
    if expect.kind is PromptKind.REQUEST:
        phrases = _request_phrases(vocabulary)
    elif expect.slot not in SLOTS:
        raise ValueError(f"{expect.kind.value} expectation needs a slot, got {expect.slot!r}")
    elif expect.kind is PromptKind.ASK_SLOT:
        whole = _request_sentences(vocabulary, 2) if takes_whole_answers(vocabulary) else ()
        phrases = list(dict.fromkeys((*_slot_phrases(vocabulary, expect.slot), *whole)))
    else:
        phrases = _confirm_phrases(vocabulary, expect.slot)
    jsgf = _jsgf(expect, vocabulary)
    words = {w for p in phrases for w in p.split()}
    words |= {w for alt in (*REQUEST_LEADS, *ARTICLES, *_AFTER) for w in alt.split()}
    if expect.slot in _SLOT_BEFORE:
        words |= {w for alt in _SLOT_BEFORE[expect.slot] for w in alt.split()}
    return Grammar(expect, tuple(phrases), jsgf, frozenset(words))


def all_words(vocabulary: Vocabulary) -> frozenset[str]:
    """Every word any grammar over this vocabulary can use (for start-up lexicon checks)."""
    words: set[str] = set()
    for expect in expectations(vocabulary):
        words |= build_grammar(expect, vocabulary).words
    return frozenset(words)


def expectations(vocabulary: Vocabulary) -> tuple[Expectation, ...]:
    """One expectation of each shape: the request, every slot question, a confirm per slot."""
    out = [Expectation(PromptKind.REQUEST)]
    for slot in SLOTS:
        out.append(Expectation(PromptKind.ASK_SLOT, slot=slot))
        values = vocabulary.values(slot)
        if values:
            out.append(Expectation(PromptKind.CONFIRM, slot=slot, value=values[0]))
    return tuple(out)

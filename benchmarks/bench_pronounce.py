"""How close espeak-ng's pronunciations, mapped to CMU phones, come to pocketsphinx's cmudict.

    .venv/bin/python benchmarks/bench_pronounce.py [WORD ...]

For words cmudict has (default: the building's names and the request words), the phone error
rate of `speech.pronounce.pronunciations` against cmudict's first pronunciation (stress
digits dropped), and each word where they differ. docs/building.md quotes it.
"""

from __future__ import annotations

import argparse
import os
import re
from pathlib import Path

import jiwer
import pocketsphinx

from speech.pronounce import pronunciations

ROOT = Path(__file__).resolve().parent.parent
CARRIER_WORDS = ("room", "office", "twenty", "thirty", "please")
"""Words of the request sentences this benchmark also compares (a sample: the grammar has
more, `speech.grammar.all_words`)."""


def building_words() -> list[str]:
    """The building's people and items (`examples/building-people.lp`), then `CARRIER_WORDS`."""
    from reasoning.kb import KnowledgeBase
    from sim_world.office_map import load_map

    office = load_map(ROOT / "sim_world" / "maps" / "building.toml")
    vocabulary = KnowledgeBase.load(office, [ROOT / "examples" / "building-people.lp"]).vocabulary
    return [*vocabulary.persons, *vocabulary.items, *CARRIER_WORDS]


def cmudict() -> dict[str, str]:
    path = os.path.join(pocketsphinx.get_model_path(), "en-us", "cmudict-en-us.dict")
    out: dict[str, str] = {}
    with open(path, encoding="utf-8") as f:
        for line in f:
            word, _, phones = line.strip().partition(" ")
            if "(" not in word:
                out[word] = re.sub(r"\d", "", phones)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("words", nargs="*", help="words to compare (default: the building's)")
    args = ap.parse_args()
    cmu = cmudict()
    words = [w for w in (args.words or building_words()) if w in cmu]
    ours = pronunciations(words)
    refs, hyps = [cmu[w] for w in words], [ours[w] for w in words]
    same = sum(r == h for r, h in zip(refs, hyps, strict=True))
    print(f"{len(words)} words: phone error rate {jiwer.wer(refs, hyps):.1%} against cmudict, "
          f"{same} the same")
    for w, r, h in zip(words, refs, hyps, strict=True):
        if r != h:
            print(f"  {w:10s} cmudict {r:20s} espeak-ng {h}")


if __name__ == "__main__":
    main()

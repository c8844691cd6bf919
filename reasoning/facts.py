"""The map and the bundled programs as P-log text: what the knowledge base's queries combine."""

from __future__ import annotations

import itertools
from collections import Counter
from collections.abc import Mapping, Sequence
from fractions import Fraction
from importlib import resources

from reasoning.store import factor_key
from sim_world.office_map import OfficeMap


def program_text(name: str) -> str:
    """The text of a bundled program in reasoning/programs."""
    return (resources.files("reasoning") / "programs" / name).read_text(encoding="utf-8")


def map_facts(office: OfficeMap) -> str:
    """The map as P-log facts: areas, factors and which areas they affect (no cells: too big)."""
    lines = [f"area({a})." for a in office.area_names]
    lines += [f"map_room({r})." for r in office.rooms]
    for f in office.factors:
        lines.append(f"factor({f.name}).")
        lines += [f"factor_value({f.name},{v})." for v in f.values]
        lines += [f"affects({f.name},{a})." for a in f.affects]
    if "elevator" in office.area_names:
        lines.append("elevator(elevator).")
    for area in office.area_names:
        affecting = sorted((f for f in office.factors if area in f.affects), key=lambda f: f.name)
        for combo in itertools.product(*(f.values for f in affecting)):
            pairs = tuple(zip((f.name for f in affecting), combo, strict=True))
            body = [f"at_area({area})", "act_move(M)"] + [f"curr_factor({f},{v})" for f, v in pairs]
            lines.append(f"ctx({area},M,{factor_key(pairs)}) :- " + ", ".join(body) + ".")
            cond = [f"curr_factor({f},{v})" for f, v in pairs]
            lines.append(f"area_key({area},{factor_key(pairs)})"
                         + (" :- " + ", ".join(cond) if cond else "") + ".")
    return "\n".join(lines) + "\n"


def owner_share_facts(offices: Mapping[str, str], strength: Fraction = Fraction(3, 5)) -> str:
    """``owner_share(N, "p")`` for each number N of owners a room has: `strength` split N ways.

    request.lp gives each owner of the requested room that share of the person probability;
    P-log probabilities are constants, so the division is done here.
    """
    counts = sorted(set(Counter(offices.values()).values()))
    return "".join(f'owner_share({n},"{strength / n}").\n' for n in counts)


def without_lines(text: str, drop: Sequence[str]) -> str:
    """The text without the lines that mention any of `drop` (used to cut random attributes)."""
    out = [ln for ln in text.splitlines() if not any(d in ln for d in drop)]
    return "\n".join(out) + "\n"


def rules_out(pr_line: str, excluded: Sequence[str]) -> bool:
    """Whether a generated pr-atom line names a context whose factor values are excluded."""
    head = pr_line.partition("move_outcome(")[2]
    if not head:
        return False
    key = head.split(",")[2] + ","  # area, move, factor key, outcome
    return any(part + "," in excluded for part in key[:-1].split("__"))

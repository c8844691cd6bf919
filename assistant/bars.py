"""Text bars for probabilities, the one drawing of a belief.

`monitor`, `chat --verbose` and the experiments' printed trials share it, so a belief reads the
same wherever it is shown.
"""

from __future__ import annotations

FILLED = "█"
"""Glyph of the filled share of a bar."""
EMPTY = "·"
"""Glyph of the rest, so bars of one width line up in columns."""


def bar(p: float, width: int) -> str:
    """`p` in [0, 1] as `width` glyphs: ``round(p * width)`` filled, the rest empty.

    A `p` outside [0, 1] (rounding in a sum of floats) is drawn as 0 or a full bar.
    """
    filled = max(0, min(width, round(p * width)))
    return FILLED * filled + EMPTY * (width - filled)

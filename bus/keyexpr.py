"""Zenoh key-expression syntax checks and matching, so both transports accept the same keys.

A key is chunks separated by ``/`` (no empty chunk, no leading or trailing ``/``). In an
expression a chunk may be ``*`` (exactly one chunk), ``**`` (zero or more chunks) or contain
``$*`` (any run of characters inside one chunk). Concrete keys (what is published, what a
token is declared on) contain none of ``*``, ``$``, ``?``, ``#``.
"""

from __future__ import annotations

import re
from functools import lru_cache

from bus.errors import BadInputError

_FORBIDDEN = re.compile(r"[?#\s]")


def check_key(key: str) -> str:
    """Return ``key`` if it is a valid concrete key, else raise BadInputError."""
    check_expr(key)
    if "*" in key or "$" in key:
        raise BadInputError(f"bad key {key!r}: a published key cannot contain wildcards")
    return key


def check_batch_s(batch_s: float) -> float:
    """Return ``batch_s`` if it is a usable batch period (seconds, positive), else ValueError."""
    if batch_s <= 0:
        raise ValueError(f"batch_s must be positive, not {batch_s}")
    return batch_s


def check_expr(expr: str) -> str:
    """Return ``expr`` if it is a valid key expression, else raise BadInputError."""
    if not expr or _FORBIDDEN.search(expr):
        raise BadInputError(f"bad key expression {expr!r}: empty or contains '?', '#' or space")
    for chunk in expr.split("/"):
        if not chunk:
            raise BadInputError(f"bad key expression {expr!r}: empty chunk (check the slashes)")
        if chunk in ("*", "**"):
            continue
        if "*" in chunk.replace("$*", ""):
            raise BadInputError(
                f"bad key expression {expr!r}: '*' must be a whole chunk or written '$*'"
            )
        if "$" in chunk.replace("$*", ""):
            raise BadInputError(f"bad key expression {expr!r}: '$' only in '$*'")
    return expr


@lru_cache(maxsize=256)
def _chunk_regex(chunk: str) -> re.Pattern[str]:
    return re.compile("^" + ".*".join(re.escape(p) for p in chunk.split("$*")) + "$")


def _chunk_matches(pattern: str, chunk: str) -> bool:
    if pattern == "*":
        return True
    if "$*" in pattern:
        return _chunk_regex(pattern).match(chunk) is not None
    return pattern == chunk


@lru_cache(maxsize=4096)
def matches(expr: str, key: str) -> bool:
    """True when the concrete ``key`` is in the set ``expr`` denotes."""
    return _match(tuple(expr.split("/")), tuple(key.split("/")))


def _match(pat: tuple[str, ...], key: tuple[str, ...]) -> bool:
    if not pat:
        return not key
    head = pat[0]
    if head == "**":
        return any(_match(pat[1:], key[i:]) for i in range(len(key) + 1))
    return bool(key) and _chunk_matches(head, key[0]) and _match(pat[1:], key[1:])

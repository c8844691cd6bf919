"""The area test that must confirm one pair's drift before an area's counts are forgotten."""

from __future__ import annotations

import numpy as np

from reasoning.learning import CellKey, confirmed_changes
from reasoning.store import Context

ALPHA = 1e-6
SETTING = (("time", "noon"),)


def _area(n_cells: int, counts: tuple[int, ...], area: str = "ba4"
          ) -> tuple[dict[CellKey, tuple[int, ...]], dict[CellKey, Context]]:
    table: dict[CellKey, tuple[int, ...]] = {}
    ctx: dict[CellKey, Context] = {}
    for i in range(n_cells):
        for move in ("up", "down"):
            key = (SETTING, (i, 0), move)
            table[key] = counts
            ctx[key] = Context(area, (), move)
    return table, ctx


def test_one_unlucky_window_in_a_stationary_area_is_not_a_change() -> None:
    # br 0.7: a stay has probability ~.72; 20 stays in a row happen about once in 800 windows
    table, ctx = _area(10, (28, 1, 1, 70, 0))
    key = (SETTING, (3, 0), "up")
    table[key] = (0, 0, 0, 20, 0)
    assert confirmed_changes(table, ctx, {key}, ALPHA) == set()


def test_a_real_change_is_confirmed_by_one_window() -> None:
    # learned at br 0.1 (stays ~.1), then the world went to br 0.7
    table, ctx = _area(10, (85, 3, 2, 10, 0))
    key = (SETTING, (3, 0), "up")
    table[key] = (6, 0, 0, 14, 0)
    assert confirmed_changes(table, ctx, {key}, ALPHA) == {("ba4", ())}


def test_only_the_drifted_area_is_confirmed() -> None:
    table, ctx = _area(10, (85, 3, 2, 10, 0))
    other_t, other_c = _area(10, (85, 3, 2, 10, 0), area="ba1")
    other_t = {(k[0], (k[1][0] + 100, 0), k[2]): v for k, v in other_t.items()}
    other_c = {(k[0], (k[1][0] + 100, 0), k[2]): v for k, v in other_c.items()}
    table.update(other_t)
    ctx.update(other_c)
    key = (SETTING, (3, 0), "up")
    table[key] = (6, 0, 0, 14, 0)
    assert confirmed_changes(table, ctx, {key}, ALPHA) == {("ba4", ())}


def test_nothing_else_known_means_nothing_to_forget_and_confirms() -> None:
    key = (SETTING, (0, 0), "up")
    table = {key: (0, 0, 0, 20, 0)}
    ctx = {key: Context("ba4", (), "up")}
    assert confirmed_changes(table, ctx, {key}, ALPHA) == {("ba4", ())}


def test_stationary_windows_are_not_confirmed() -> None:
    # a stationary area (4,000 samples) and 2,000 windows of the same distribution, each taken
    # as a pair's alarm: at 1e-6 the area test confirms none
    rng = np.random.default_rng(0)
    p = np.array([0.27, 0.01, 0.01, 0.71, 0.0])
    table, ctx = _area(20, (0, 0, 0, 0, 0))
    for k in table:
        table[k] = tuple(int(x) for x in rng.multinomial(100, p))
    key = (SETTING, (3, 0), "up")
    confirmed = 0
    for _ in range(2000):
        table[key] = tuple(int(x) for x in rng.multinomial(20, p))
        confirmed += bool(confirmed_changes(table, ctx, {key}, ALPHA))
    assert confirmed == 0

"""`LearnedKnowledge.pooled`: the one pooling of learned counts that reports read."""

from reasoning.store import Context, LearnedKnowledge, OutcomeCounts

NOON = (("time", "noon"),)


def _learned() -> LearnedKnowledge:
    return LearnedKnowledge("m", entries=(
        OutcomeCounts(Context("ba1", NOON, "up"), (6, 2, 0)),
        OutcomeCounts(Context("ba1", NOON, "down"), (3, 0, 1)),
        OutcomeCounts(Context("ba1", (), "up"), (1, 1, 0)),  # 2 samples: not known
        OutcomeCounts(Context("open", (), "left"), (0, 0, 0)),
    ), known_threshold=3)


def test_counts_are_summed_over_moves_per_area_and_factor_values() -> None:
    assert _learned().pooled() == {("ba1", ()): (1, 1, 0), ("ba1", NOON): (9, 2, 1)}


def test_known_only_leaves_out_contexts_below_the_threshold() -> None:
    assert _learned().pooled(known_only=True) == {("ba1", NOON): (9, 2, 1)}


def test_groups_come_sorted_by_area_then_factor_values() -> None:
    assert list(_learned().pooled()) == [("ba1", ()), ("ba1", NOON)]

"""`pr_atoms` does not rule out, by a thin sample's chance zero, an outcome its area has.

Counts are in nav's outcome order: intended, veer left, veer right, stay, trapped.
"""

from reasoning.store import Context, LearnedKnowledge, OutcomeCounts, pr_atoms, rules_out_seen


def test_a_thin_sample_without_traps_is_pooled_with_an_area_that_has_them() -> None:
    # 60 moves with no trap, where the area's other 280 moves had 6 (2 %): chance, not a
    # trap-free move (0.98 ** 60 = .30)
    assert rules_out_seen((6, 2, 0, 52, 0), (56, 5, 3, 270, 6))


def test_a_context_that_saw_every_outcome_of_its_area_keeps_its_rates() -> None:
    assert not rules_out_seen((6, 1, 1, 51, 1), (56, 5, 3, 270, 6))


def test_a_zero_that_the_counts_support_is_kept() -> None:
    # 200 moves without a stay where the other moves stay half the time: a real difference
    assert not rules_out_seen((200, 0, 0, 0, 0), (300, 0, 0, 300, 0))


def test_a_lone_move_or_an_outcome_no_move_saw_keeps_its_rates() -> None:
    assert not rules_out_seen((6, 2, 0, 52, 0), (6, 2, 0, 52, 0))
    assert not rules_out_seen((6, 2, 0, 52, 0), (56, 5, 0, 275, 0))


def test_pr_atoms_give_a_pooled_context_its_areas_rates_and_leave_the_others() -> None:
    learned = LearnedKnowledge("m", entries=(
        OutcomeCounts(Context("ba4", (), "down"), (6, 2, 0, 52, 0)),
        OutcomeCounts(Context("ba4", (), "up"), (50, 3, 3, 218, 6)),
        OutcomeCounts(Context("open", (), "up"), (95, 2, 1, 2, 0)),
    ), known_threshold=5)
    text = pr_atoms(learned)
    assert "% pooled: down in ba4 (none)" in text
    down = [line for line in text.splitlines() if "move_outcome(ba4,down" in line]
    assert down == [
        '&pr { move_outcome(ba4,down,none,intended) } = "56/340".',
        '&pr { move_outcome(ba4,down,none,veer_left) } = "5/340".',
        '&pr { move_outcome(ba4,down,none,veer_right) } = "3/340".',
        '&pr { move_outcome(ba4,down,none,stay) } = "270/340".',
        '&pr { move_outcome(ba4,down,none,trapped) } = "6/340".',
    ]
    assert '&pr { move_outcome(ba4,up,none,trapped) } = "6/280".' in text
    assert '&pr { move_outcome(open,up,none,intended) } = "95/100".' in text

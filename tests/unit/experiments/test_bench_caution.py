"""`bench caution`'s claim checks: the paper's Table 1 claims read off one curve."""

from __future__ import annotations

from experiments.caution import check_claims


def _rows(qa: dict[float, float], ident: dict[float, float]) -> list[dict[str, float]]:
    return [{"model_br": br, "qa_cost": qa[br], "identified": ident[br]} for br in qa]


def _holds(claims: list[dict[str, object]]) -> list[bool]:
    return [bool(c["holds"]) for c in claims]


def test_a_rising_curve_cannot_ask_less_than_its_own_point_at_0_3() -> None:
    qa = {0.1: 19.0, 0.3: 20.0, 0.5: 21.0, 0.7: 22.0}
    ident = {0.1: 0.85, 0.3: 0.87, 0.5: 0.88, 0.7: 0.89}
    claims = check_claims(_rows(qa, ident))
    assert claims[0]["claim"].startswith("KRR-RL's QA cost rises")
    assert _holds(claims) == [True, True, False, False, False, True, True]


def test_the_papers_shape_passes_every_check() -> None:
    # the curve the paper's figures need: above all three at 0.3, rising 0.1 -> 0.5 -> 0.7
    qa = {0.1: 18.73, 0.3: 20.9, 0.5: 18.98, 0.7: 20.56}
    ident = {0.1: 0.932, 0.3: 0.85, 0.5: 0.927, 0.7: 0.905}
    assert all(_holds(check_claims(_rows(qa, ident))))

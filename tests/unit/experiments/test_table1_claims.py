"""Table 1's claim checker and the paper's p-value protocol on made-up rows and rewards."""

from __future__ import annotations

from typing import Any

import numpy as np

from experiments.table1 import check_claims, paper_protocol


def _rows(krr_qa: tuple[float, float, float], static_qa: float = 20.5) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    for br, qa, fs, fk in zip((0.1, 0.5, 0.7), krr_qa, (.98, .86, .72), (.97, .93, .86),
                              strict=True):
        rows.append({"br": br, "policy": "static", "reward": 50.0, "fulfilled": fs,
                     "qa_cost": static_qa, "qa_se": 0.06})
        rows.append({"br": br, "policy": "krr-rl", "reward": 60.0, "fulfilled": fk,
                     "qa_cost": qa, "qa_se": 0.06, "p_value": 0.001})
    return rows


def test_every_claim_holds_on_rows_made_to_hold_them() -> None:
    assert all(check_claims(_rows((19.9, 20.8, 21.5))).values())


def test_a_falling_qa_cost_and_a_slow_first_br_fail_their_claims() -> None:
    claims = check_claims(_rows((20.9, 20.8, 21.5)))
    assert not claims["asks less at br 0.1"]
    assert not claims["KRR-RL's QA cost rises with br"]
    assert claims["fulfils more at br 0.5 and 0.7"] and claims["static QA cost flat"]


def test_paper_protocol_share_follows_the_effect() -> None:
    rng = np.random.default_rng(0)
    same = rng.normal(0, 50, 5000)
    better = rng.normal(40, 50, 5000)
    out = paper_protocol({0.1: (same, same.copy()), 0.7: (same, better)},
                         np.random.default_rng(1), repeats=200)
    by = {r["br"]: r for r in out}
    assert by[0.1]["share_p_below_05"] < 0.15  # no effect: about the test's 5 %
    assert by[0.7]["share_p_below_05"] > 0.95
    assert by[0.7]["repeats"] == 200 and by[0.7]["sample"] == 100

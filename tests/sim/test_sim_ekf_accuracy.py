"""A shorter run of benchmarks/bench_ekf.py: EKF error against the truth, walkers active."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.sim, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[2]


def test_ekf_accuracy_over_a_five_minute_tour() -> None:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "bench_ekf.py"), "--minutes", "5",
         "--seed", "3", "--json"],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=600, check=True)
    r = json.loads(out.stdout.strip().splitlines()[-1])
    assert r["pos_rmse_m"] < 0.05
    assert r["head_rmse_deg"] < 2.0
    assert not r["diverged"]
    assert r["moves_blocked"] > 0  # the walkers really were in the way
    assert r["tasks"] >= 5 and r["tasks_succeeded"] == r["tasks"]

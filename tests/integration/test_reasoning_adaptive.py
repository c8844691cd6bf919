"""bench adaptive's world and a small end-to-end run (the full run is marked slow)."""

from pathlib import Path

import pytest

from assistant.settings import CommonSettings
from bus.errors import BadInputError
from experiments import adaptive
from experiments.common import BenchContext

DATA = Path(__file__).resolve().parents[1] / "unit" / "reasoning" / "data"


def test_experiment_office_adds_the_lower_corridor_and_the_time_factor() -> None:
    office = adaptive.experiment_office(None)
    assert office.name == "office_small-adaptive"
    assert "ba5" in office.areas
    (factor,) = office.factors
    assert factor.name == "time" and set(factor.affects) == set(adaptive.AFFECTED)
    noon = adaptive.world(office, "noon")
    rates = {ba.name: ba.blocking_rate for ba in noon.blocking_areas}
    assert rates["ba5"] == 0.9 and rates["ba1"] == 0.1


def test_experiment_rejects_maps_without_its_areas() -> None:
    with pytest.raises(BadInputError, match="bench adaptive needs areas"):
        adaptive.experiment_office(DATA / "tiny_office.toml")


@pytest.mark.slow
def test_krr_rl_beats_the_baseline(tmp_path: Path) -> None:
    settings = CommonSettings(map_path=None, kb_paths=(), state_dir=tmp_path, seed=0,
                              json=True)
    result = adaptive.run(BenchContext(settings, trials=400, out_dir=tmp_path, progress=False))
    rows = {r["policy"]: r for r in result.rows}
    assert rows["krr-rl"]["success_rate"] > rows["baseline"]["success_rate"]
    assert result.plots[0].exists()

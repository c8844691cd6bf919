from pathlib import Path

import pytest

from sim_world.office_map import OfficeMap, load_map

DATA = Path(__file__).resolve().parent / "data"


@pytest.fixture(scope="session")
def tiny_office() -> OfficeMap:
    return load_map(DATA / "tiny_office.toml")

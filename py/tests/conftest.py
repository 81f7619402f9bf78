from pathlib import Path

import pytest

from robocook.data import real_data_dir

REAL = Path(real_data_dir())


@pytest.fixture(scope="session")
def real_data() -> Path:
    assert REAL.is_dir(), f"real data not found at {REAL} (set ROBOCOOK_REAL_DATA)"
    return REAL

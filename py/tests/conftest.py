import os
from pathlib import Path

import pytest

REAL = Path(os.environ.get("ROBOCOOK_REAL_DATA", Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "robocook-real"))


@pytest.fixture(scope="session")
def real_data() -> Path:
    assert REAL.is_dir(), f"real data not found at {REAL} (set ROBOCOOK_REAL_DATA)"
    return REAL

import os
import sys
from pathlib import Path

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")
TESTS = Path(__file__).parent
sys.path.insert(0, str(TESTS))
REPO = TESTS.parent


@pytest.fixture(scope="session")
def repo() -> Path:
    return REPO


@pytest.fixture(scope="session")
def boom40():
    from boompump.boom.boomfile import load_boom

    return load_boom()

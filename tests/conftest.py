import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("MPO_SHARED_DIR", REPO.parent / "shared"))
REAL_PANORAMA = SHARED / "real" / "sparse_mpo_depth_sample.npy"


def real_file(name: str) -> Path:
    """A real scan of ../shared/real beside the checkout: CI has them (a missing one fails
    there); elsewhere the test is skipped."""
    path = SHARED / "real" / name
    if not path.is_file():
        if os.environ.get("CI"):
            pytest.fail(f"{path} is missing (set MPO_SHARED_DIR)")
        pytest.skip(f"{path} not found beside this checkout")
    return path


@pytest.fixture
def real_panorama() -> Path:
    """The one real Sparse MPO panorama."""
    return real_file(REAL_PANORAMA.name)


@pytest.fixture(scope="session")
def cache_dir(tmp_path_factory) -> Path:
    """A cache folder holding the tiny synthetic MPO, simulated once per session."""
    from mpo_lightning.data import build_synthetic

    root = tmp_path_factory.mktemp("cache")
    build_synthetic(root / "synthetic-tiny-seed0", "tiny", seed=0, workers=2)
    return root

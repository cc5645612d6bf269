import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("MPO_SHARED_DIR", REPO.parent / "shared"))
REAL_PANORAMA = SHARED / "real" / "sparse_mpo_depth_sample.npy"


@pytest.fixture
def real_panorama() -> Path:
    """The one real Sparse MPO panorama, in ../shared beside the checkout (CI has it)."""
    if not REAL_PANORAMA.is_file():
        if os.environ.get("CI"):
            pytest.fail(f"{REAL_PANORAMA} is missing (set MPO_SHARED_DIR)")
        pytest.skip(f"{REAL_PANORAMA} not found beside this checkout")
    return REAL_PANORAMA


@pytest.fixture(scope="session")
def cache_dir(tmp_path_factory) -> Path:
    """A cache folder holding the tiny synthetic MPO, simulated once per session."""
    from mpo_lightning.data import build_synthetic

    root = tmp_path_factory.mktemp("cache")
    build_synthetic(root / "synthetic-tiny-seed0", "tiny", seed=0, workers=2)
    return root


TINY = ["data.preset=tiny", "trainer.max_epochs=1"]


def run_train(*overrides: str, cache_dir: Path, output_root: Path, multirun: bool = False,
              timeout: int = 300, env: dict | None = None, width: float | None = 0.125
              ) -> subprocess.CompletedProcess:
    """The real entry point in a subprocess, on the tiny synthetic MPO; ``width=None`` for the
    member fusions, whose configs have no width of their own."""
    cmd = [sys.executable, "-m", "mpo_lightning.train", *(["-m"] if multirun else []), *TINY,
           *([f"model.width={width}"] if width else []),
           f"paths.cache_dir={cache_dir}", f"paths.output_root={output_root}", *overrides]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=output_root,
                          env={**os.environ, **(env or {})})


def beam_grid_points(ranges=10.0, intensity=100.0) -> np.ndarray:
    from mpo_lightning.data.projection import beam_directions

    d = beam_directions()
    r = np.broadcast_to(np.asarray(ranges, np.float32), (len(d),))[:, None]
    return np.column_stack([d * r, np.full(len(d), intensity)]).astype(np.float32)

import os
from pathlib import Path

import pytest

# Under pytest-xdist (``make test`` runs two workers) each worker's torch, and every training
# subprocess it starts, takes one thread: two workers on two cores, not four threads.
if os.environ.get("PYTEST_XDIST_WORKER"):
    os.environ.setdefault("OMP_NUM_THREADS", "1")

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


@pytest.fixture(scope="session")
def table3_tiny(cache_dir, tmp_path_factory) -> dict:
    """``reproduce table3`` once on one tiny fold, for the tests of the driver and of the
    member fusions (its six runs are a minute of the suite; both tests are in the xdist
    group ``table3``, so one worker runs it): the output folder, the command line's
    arguments and what the driver printed."""
    import contextlib
    import io

    from mpo_lightning import reproduce
    from tests.helpers import NO_TEST_FIGURES

    root = tmp_path_factory.mktemp("table3")
    args = ["table3", "quick=true", "folds=0", f"outputs={root}", "--",
            "data.preset=tiny", "trainer.max_epochs=1", "model_width=0.125",
            f"paths.cache_dir={cache_dir}", *NO_TEST_FIGURES]
    printed = io.StringIO()
    with pytest.MonkeyPatch.context() as mp, contextlib.redirect_stdout(printed):
        mp.chdir(root)
        rc = reproduce.main(args)
    return {"root": root, "args": args, "rc": rc, "out": printed.getvalue()}

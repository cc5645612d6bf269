"""Helpers of the test suite: the real entry point run on the tiny profile, and a full beam grid."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
FIXTURES = REPO / "tests" / "fixtures"
FIXTURE = FIXTURES / "vgg_w0.0625_e9bf703.ckpt"  # a tiny vgg checkpoint written by e9bf703

# conf/experiment/tiny.yaml (tiny preset, filters x 0.125, one epoch), in the folder the tests
# read ("default")
TINY = ["experiment=tiny", "experiment_name=default"]
# for runs whose test reads neither Grad-CAM nor the rotation sweep: those two are about 40 %
# of a tiny run (the sweep tests the test set 12 more times)
NO_TEST_FIGURES = ("~callbacks.gradcam", "~callbacks.rotation")


def run_train(*overrides: str, cache_dir: Path, output_root: Path, multirun: bool = False,
              timeout: int = 300, env: dict | None = None) -> subprocess.CompletedProcess:
    """The real entry point in a subprocess, on the tiny synthetic MPO."""
    cmd = [sys.executable, "-m", "mpo_lightning.train", *(["-m"] if multirun else []), *TINY,
           f"paths.cache_dir={cache_dir}", f"paths.output_root={output_root}", *overrides]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=output_root,
                          env={**os.environ, **(env or {})})


def tiny_config(*overrides: str, cache_dir: Path, output_root: Path):
    """The entry point's config as Hydra composes it for ``run_train``'s command line, for
    checks that need ``train(cfg)`` in this process (no interpreter start per call)."""
    from hydra import compose, initialize_config_dir

    from mpo_lightning.runs import config as _resolvers  # noqa: F401  (the config's resolvers)

    conf = Path(__file__).resolve().parents[1] / "conf"
    with initialize_config_dir(str(conf), version_base="1.3"):
        return compose("train", overrides=[*TINY, f"paths.cache_dir={cache_dir}",
                                           f"paths.output_root={output_root}", *overrides])


def beam_grid_points(ranges=10.0, intensity=100.0) -> np.ndarray:
    from mpo_lightning.data.projection import beam_directions

    d = beam_directions()
    r = np.broadcast_to(np.asarray(ranges, np.float32), (len(d),))[:, None]
    return np.column_stack([d * r, np.full(len(d), intensity)]).astype(np.float32)


class FirstBatchLoss:
    """A Lightning callback (``+callbacks.first._target_=tests.helpers.FirstBatchLoss``) that
    keeps the first training batch and the model's loss on it, in eval mode (no dropout, running
    statistics), before any step: what a run starts from."""

    seen: dict = {}

    def __new__(cls):
        import lightning as L
        import torch
        import torch.nn.functional as F

        class _Callback(L.Callback):
            def on_train_batch_start(self, trainer, pl_module, batch, batch_idx):
                if trainer.global_step == 0 and "loss" not in cls.seen:
                    x, y = batch
                    pl_module.eval()
                    with torch.no_grad():
                        cls.seen.update(x=x.detach().clone(), y=y.clone(),
                                        loss=float(F.cross_entropy(pl_module(x).float(), y)))
                    pl_module.train()

        return _Callback()


class SigtermAt:
    """A Lightning callback (``+callbacks.stop._target_=tests.helpers.SigtermAt``, ``hook=``)
    whose process sends itself SIGTERM at that hook, once: a scheduler's preemption there.
    ``record``: a file where, when the run stops, it writes how many training steps ended."""

    def __new__(cls, hook: str, record: str | None = None):
        import json
        import signal

        import lightning as L

        class _Callback(L.Callback):
            sent, steps = False, 0

            def _send(self, *args):
                if not self.sent:
                    self.sent = True
                    os.kill(os.getpid(), signal.SIGTERM)

            def on_train_batch_end(self, *args):
                self.steps += 1

            def on_exception(self, *args):
                if record:
                    Path(record).write_text(json.dumps({"steps": self.steps}))

        setattr(_Callback, hook, _Callback._send)
        return _Callback()


def untimed(runs) -> dict:
    """``reproduce.estimate`` for tests of the plan, not of its timing."""
    return {"train": 0.0, "test": 0.0}


def assert_picture(path: Path, wide: bool = False) -> np.ndarray:
    """``path`` is a PNG that shows something: decodable, at least 100 pixels a side, not one
    colour; ``wide``: wider than it is tall (a timeline). Returns its pixels."""
    from matplotlib.image import imread

    pixels = imread(str(path))
    assert pixels.ndim == 3 and min(pixels.shape[:2]) >= 100, (path, pixels.shape)
    assert pixels[..., :3].std() > 0.02, f"{path}: blank"
    if wide:
        assert pixels.shape[1] > pixels.shape[0], (path, pixels.shape)
    return pixels


def assert_valid_area(area, length: float) -> int:
    """A simulated area (``data/synthetic``'s ``Area``) is a well-formed mesh with known
    materials and a drive inside its ``length`` metres; returns its triangle count."""
    from mpo_lightning.data.synthetic.scenes import MATERIALS

    vertices, triangles, materials = area.parts.merged()
    assert len(triangles) == len(materials) > 0 and triangles.max() < len(vertices)
    assert materials.max() < len(MATERIALS) and np.isfinite(vertices).all()
    lo, hi = area.x_range
    assert 0 <= lo < hi <= length and area.lane > 0
    return len(triangles)

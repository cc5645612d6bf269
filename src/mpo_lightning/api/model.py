"""A trained model as a Python object: :func:`load_model`, then ``predict`` one scan or
``predict_many`` files and recordings (the rows of ``python -m mpo_lightning.predict``)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch

from ..core.errors import ConfigError
from ..data.inputs import read_input
from ..models.inference import load_predictor
from ..viz.timeline import ood_score
from .rows import predict_rows, resolve_inputs
from .scans import LidarScan


@dataclass(frozen=True)
class Prediction:
    """A scan's category, the probability of each category, the category's probability and
    the out-of-distribution score (the normalised entropy: 0 sure, 1 no idea)."""
    category: str
    probabilities: dict[str, float]
    confidence: float
    ood: float


class Model:
    """A checkpoint (``.ckpt``, loaded the safe way unless ``trust``) or an exported ``.onnx``
    model, ready for inference (:func:`load_model`)."""

    def __init__(self, path: str | Path, precision: str = "auto", trust: bool = False):
        self.path, self.precision, self.trust = Path(path), precision, trust
        self._predictor, self.hp = load_predictor(self.path, precision, trust)

    @property
    def classes(self) -> list[str]:
        return list(self.hp["class_names"])

    @property
    def modality(self) -> str:
        return self.hp.get("modality") or "depth"

    def __repr__(self) -> str:
        return f"Model({str(self.path)!r}: {self.hp['model_name']} on {self.modality})"

    def predict(self, scan: LidarScan | str | Path) -> Prediction:
        """One scan (:func:`read_scan`'s, or a file, projected on the model's sensor)."""
        x = scan.input_for(self.hp) if isinstance(scan, LidarScan) else read_input(scan, self.hp)
        return self.predict_inputs(x[None])[0]

    def probabilities(self, x: torch.Tensor) -> torch.Tensor:
        """The class probabilities (N, K) of model inputs (N, C, H, W)."""
        return self._predictor(x)

    def predict_inputs(self, x: torch.Tensor) -> list[Prediction]:
        """Model inputs (N, C, H, W), as ``LidarScan.input_for`` makes them."""
        probs = self.probabilities(x)
        names = self.classes
        ood = ood_score(probs.numpy())
        return [Prediction(names[int(p.argmax())], dict(zip(names, map(float, p))), float(p.max()),
                           float(o)) for p, o in zip(probs, ood)]

    def predict_many(self, inputs=None, *, labels: str | Path | None = None, sensor=None,
                     smooth: str = "none", batch_size: int = 16, every_n: int = 1,
                     topic: str | None = None, stickiness: float = 0.95, alpha: float = 0.3,
                     abstain: float | None = None) -> list[dict]:
        """The rows ``predict`` writes to its CSV, for ``inputs``: a file, folder or glob, or a
        list of them, scans and recordings (one row per rotation). ``labels``: a
        ``file,category[,sensor]`` CSV (its files are the inputs when ``inputs`` is None):
        adds ``label`` and ``correct``; ``sensor``: the preset of every input the CSV does not
        name (default: the model's own); ``smooth``: none, ema or hmm along a recording;
        ``abstain``: an ``ood`` threshold above which the category is ``unknown``."""
        if inputs is None and not labels:
            raise ConfigError("predict_many: give inputs (a file, folder, glob or a list) or labels=")
        files, labelled, sensor_of = resolve_inputs(inputs, labels, sensor)
        rows, _ = predict_rows(self._predictor, self.hp, files, sensor_of, batch_size, every_n,
                               topic, smooth, stickiness, alpha, labelled, abstain)
        return rows


def load_model(path: str | Path, precision: str = "auto", trust: bool = False) -> Model:
    """A checkpoint or an exported ONNX model. ``precision``: auto (bf16 where the CPU does
    bf16 fast), bf16 or 32; ``trust``: unpickle a checkpoint that wants more than our own
    types (runs its code: only for checkpoints you made)."""
    return Model(path, precision, trust)

"""The Python API (docs/api.md)::

    import mpo_lightning as mpo
    model = mpo.load_model("model.ckpt")                  # or .onnx
    scan = mpo.read_scan("frame.pcd.bin", sensor="hdl32e")
    pred = model.predict(scan)                            # category, probabilities, confidence, ood
    rows = model.predict_many("drive.pcap", smooth="hmm") # predict's CSV rows
    cam = mpo.explain(model, scan)                        # Grad-CAM maps and figure data
    mpo.export(model, "m.onnx", quantize="int8")

The commands (``python -m mpo_lightning.predict``, ``explain``, ``export``) are these
functions with their arguments parsed and their results printed."""

from __future__ import annotations

from pathlib import Path

from .model import Model, Prediction, load_model
from .scans import LidarScan, read_scan

__all__ = ["LidarScan", "Model", "Prediction", "explain", "export", "load_model", "read_scan"]


def explain(model: Model, scan: LidarScan | str | Path, layer: str = "pool5",
            target: str = "") -> dict:
    """The Grad-CAM of ``target`` (default: the predicted category) for one scan, per stream
    at ``layer``'s resolution, with the prediction and the projection: the figure data that
    ``python -m mpo_lightning.explain data=<json> out=<png>`` draws. Needs the checkpoint
    (an ONNX model gives no gradients)."""
    from ..explain import figure_data, load

    path = scan.path if isinstance(scan, LidarScan) else Path(scan)
    sensor = scan.sensor.name if isinstance(scan, LidarScan) and scan.sensor else ""
    return figure_data(load(str(model.path), model.trust), str(model.path), str(path), layer,
                       target, sensor)


def export(model: Model | str | Path, out: str | Path, quantize: str | None = None,
           check: bool = True, probe: str | Path | None = None, calib: str | Path | None = None,
           calib_n: int = 256, fp32_layers: tuple[str, ...] | None = None,
           check_world: bool = True) -> dict:
    """The model's checkpoint exported to ONNX at ``out``, checked against PyTorch in ONNX
    Runtime; ``quantize="int8"``: calibrated on ``calib_n`` of the fold's training scans (its
    cache, or ``calib``'s) and written only where it keeps fp32's category on 99 % of the
    fold's held-out scans, else an error naming the scans that changed; ``probe``: a labels
    CSV whose scans both are compared on too; ``fp32_layers``: layers left in fp32 (``conv1``,
    ..., ``classifier``; default: the recipe's); ``check_world``: the held-out world's scans
    join the fold's in the check. ``check=False`` compares nothing and says so.
    Returns what was measured (``python -m mpo_lightning.export``'s figures)."""
    from ..deploy.onnx import export_checkpoint

    path = model.path if isinstance(model, Model) else Path(model)
    trust = model.trust if isinstance(model, Model) else False
    report = export_checkpoint(path, out, quantize or "none", check, probe,
                               None if calib is None else str(calib), calib_n, trust=trust,
                               fp32_layers=fp32_layers, check_world=check_world)
    report.pop("hp")
    return report

"""``python -m mpo_lightning.explain ckpt=<file> input=<scan or panorama> out=<png>``: Grad-CAM
of one scan (.pcd .ply .bin .npy .npz), with the predicted category and its probabilities. The
figure's data goes beside it (``<out>.json``: the probabilities, the maps at the layer's own
resolution and how the scan was projected), and ``explain data=<json> out=<png>`` draws the
same figure again from that data and the scan, with no checkpoint: a results ledger keeps the
data, not the model."""

from __future__ import annotations

import json
from pathlib import Path

import torch

from .core.cli import parse_key_values, run_tool, truthy
from .core.errors import ConfigError
from .core.io import atomic_write_json
from .data.inputs import read_input
from .data.sensors import make_sensor
from .viz.figures import grid, save
from .viz.gradcam import gradcam, upsample_circular

USAGE = (__doc__.strip() + "\n  optional: layer=pool5 target=<category> (default: the predicted one) "
         "sensor=<preset> (default: the checkpoint's, as predict's sensor=)"
         "\n  or: data=<an explain json> out=<png>")
# what read_input takes from a checkpoint's hyperparameters to make the model's input
PROJECTION = ("modality", "input_sensor", "input_intensity_scale", "input_reflectance")
DATA_VERSION = 1


def load(ckpt: str, trust: bool = False):
    """The checkpoint's model and hyperparameters, as :func:`figure_data` takes them."""
    from .models.inference import load_model

    if str(ckpt).endswith(".onnx"):
        raise ConfigError(f"ckpt={ckpt}: explain needs the checkpoint (.ckpt) the model "
                          "was exported from: Grad-CAM takes gradients, which an ONNX model "
                          "does not give")
    return load_model(ckpt, trust)


def figure_data(model, ckpt: str, scan: str, layer: str = "pool5", target: str = "",
                sensor: str = "") -> dict:
    """The prediction of ``model`` (:func:`load`'s ``(net, hp)`` of ``ckpt``) for ``scan`` and
    the Grad-CAM of ``target`` (default: the predicted category), per stream at ``layer``'s
    resolution (upsampling is linear: drawn again from these it is the same picture), with the
    projection: the checkpoint's, on ``sensor`` (a preset name) where one is given."""
    from .models.inference import probabilities

    net, hp = model
    names = list(hp["class_names"])
    if target and target not in names:
        raise ConfigError(f"target={target!r}: choose one of {', '.join(names)}")
    projection = {k: hp[k] for k in PROJECTION if k in hp}
    if sensor:
        make_sensor(sensor)  # a bad name: one line, before anything is read
        projection["input_sensor"] = sensor
    x = read_input(scan, projection)[None]
    with torch.inference_mode():
        probs = probabilities(net(x), hp["model_name"])[0]
    predicted = names[int(probs.argmax())]
    target = target or predicted
    maps = gradcam(net, x, torch.tensor([names.index(target)]), layer, size=None)
    return {"version": DATA_VERSION, "input": str(scan), "ckpt": str(ckpt),
            "model": hp["model_name"], "layer": layer, "classes": names,
            "probabilities": [round(p, 6) for p in probs.tolist()], "predicted": predicted,
            "target": target, "projection": projection,
            "maps": {stream: m[0].tolist() for stream, m in maps.items()}}


def read_figure_data(path: Path) -> dict:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ConfigError(f"data={path}: not readable as explain's figure data ({exc})") from None
    missing = [k for k in ("version", "input", "classes", "probabilities", "predicted", "target",
                           "projection", "maps") if k not in data]
    if missing or data["version"] != DATA_VERSION:
        raise ConfigError(f"data={path}: not explain's figure data (version {DATA_VERSION}): "
                          + (f"no {missing[0]!r}" if missing else f"version {data['version']}"))
    return data


def draw(data: dict, out: Path) -> None:
    """The scan's panorama (read again, projected as ``data`` says) with the Grad-CAM of each
    stream over it, and the ranking in the title."""
    x = read_input(data["input"], data["projection"])
    channel = {"": 0, "depth": 0, "reflectance": 1}
    modality = data["projection"].get("modality", "depth")
    rows = []
    for stream, m in data["maps"].items():
        cam = upsample_circular(torch.tensor(m, dtype=torch.float32)[None, None], x.shape[-2:])[0, 0]
        cam = cam.clamp_min(0).numpy()
        pano = x[min(channel[stream], x.shape[0] - 1)].numpy()
        rows.append([(pano, None, f"{Path(data['input']).name} ({modality}"
                      f"{' ' + stream if stream else ''})"),
                     (pano, cam / (cam.max() + 1e-8), f"Grad-CAM for {data['target']}")])
    ranking = ", ".join(f"{n} {100 * p:.1f}%" for n, p in
                        sorted(zip(data["classes"], data["probabilities"]), key=lambda t: -t[1]))
    save(grid(rows, suptitle=f"predicted: {data['predicted']} — {ranking}"), out)


def explain(argv: list[str]) -> dict:
    args = parse_key_values(argv, ("out",), {"ckpt": "", "input": "", "data": "", "layer": "",
                                             "target": "", "sensor": "", "trust_checkpoint": "false"},
                            USAGE)
    out = Path(args["out"])
    if args["data"]:
        given = next((k for k in ("ckpt", "input", "layer", "sensor", "target") if args[k]), None)
        if given:
            raise ConfigError(f"{given}= with data=: the figure data says its checkpoint, scan, "
                              "layer, sensor and target; give data= and out= alone")
        data = read_figure_data(Path(args["data"]))
    else:
        missing = next((k for k in ("ckpt", "input") if not args[k]), None)
        if missing:
            raise ConfigError(f"{missing}= is required (or data=<explain's json>)\n{USAGE}")
        model = load(args["ckpt"], truthy(args["trust_checkpoint"], "trust_checkpoint"))
        data = figure_data(model, args["ckpt"], args["input"], args["layer"] or "pool5",
                           args["target"], args["sensor"])
    draw(data, out)
    if not args["data"]:
        atomic_write_json(out.with_suffix(".json"), data)
    print(f"predicted: {data['predicted']}")
    for n, p in zip(data["classes"], data["probabilities"]):
        print(f"  {n:12s} {100 * p:6.2f} %")
    print(f"wrote {out}" + ("" if args["data"] else f" and {out.with_suffix('.json')}"))
    return {"predicted": data["predicted"],
            "probabilities": dict(zip(data["classes"], data["probabilities"]))}


def main() -> None:
    run_tool(explain)


if __name__ == "__main__":
    main()

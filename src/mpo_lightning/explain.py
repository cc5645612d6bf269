"""``python -m mpo_lightning.explain ckpt=<file> input=<scan or panorama> out=<png>``: Grad-CAM
of one scan (.pcd .ply .bin .npy .npz), with the predicted category and its probabilities."""

from __future__ import annotations

from pathlib import Path

import torch

from .core.cli import parse_key_values, run_tool, truthy
from .data.inputs import read_input
from .models.inference import load_model, probabilities
from .viz.figures import grid, save
from .viz.gradcam import gradcam

USAGE = __doc__.strip() + "\n  optional: layer=pool5 target=<category> (default: the predicted one)"


def explain(argv: list[str]) -> dict:
    args = parse_key_values(argv, ("ckpt", "input", "out"), {"layer": "pool5", "target": "",
                                                             "trust_checkpoint": "false"}, USAGE)
    if str(args["ckpt"]).endswith(".onnx"):
        from .core.errors import ConfigError

        raise ConfigError(f"ckpt={args['ckpt']}: explain needs the checkpoint (.ckpt) the model "
                          "was exported from: Grad-CAM takes gradients, which an ONNX model "
                          "does not give")
    net, hp = load_model(args["ckpt"], truthy(args["trust_checkpoint"], "trust_checkpoint"))
    names = list(hp["class_names"])
    x = read_input(args["input"], hp)[None]
    with torch.inference_mode():
        probs = probabilities(net(x), hp["model_name"])[0]
    pred = int(probs.argmax())
    if args["target"] and args["target"] not in names:
        from .core.errors import ConfigError

        raise ConfigError(f"target={args['target']!r}: choose one of {', '.join(names)}")
    target = names.index(args["target"]) if args["target"] else pred
    maps = gradcam(net, x, torch.tensor([target]), args["layer"])
    channel = {"": 0, "depth": 0, "reflectance": 1}
    rows = []
    for stream, m in maps.items():
        m = m[0].numpy()
        pano = x[0, min(channel[stream], x.shape[1] - 1)].numpy()
        rows.append([(pano, None, f"{Path(args['input']).name} ({hp['modality']}"
                      f"{' ' + stream if stream else ''})"),
                     (pano, m / (m.max() + 1e-8), f"Grad-CAM for {names[target]}")])
    ranking = ", ".join(f"{n} {100 * p:.1f}%" for n, p in sorted(zip(names, probs.tolist()),
                                                                 key=lambda t: -t[1]))
    fig = grid(rows, suptitle=f"predicted: {names[pred]} — {ranking}")
    save(fig, Path(args["out"]))
    print(f"predicted: {names[pred]}")
    for n, p in zip(names, probs.tolist()):
        print(f"  {n:12s} {100 * p:6.2f} %")
    print(f"wrote {args['out']}")
    return {"predicted": names[pred], "probabilities": dict(zip(names, probs.tolist()))}


def main() -> None:
    run_tool(explain)


if __name__ == "__main__":
    main()

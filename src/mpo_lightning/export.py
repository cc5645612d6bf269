"""``python -m mpo_lightning.export ckpt=<best.ckpt> out=<model.onnx>``: a trained model of the
zoo, fusions included, as an ONNX model that outputs the six class probabilities.

The input is ``panorama``: float32, N x C x 32 x 384 (dynamic N), the channels and their
scaling written into the model's metadata with the class names, the sensor and the intensity
scale it was trained with. On export the model is run in ONNX Runtime against PyTorch on the
real Sparse MPO panorama (where ``../shared/real`` or $MPO_SHARED_DIR/real has it) and on a
simulated scan of every category: the probabilities must agree within 1e-4, or nothing is
written.

``quantize=int8`` writes the model quantized for CPUs without fast bf16 (ONNX Runtime static
quantization: int8 weights per channel, uint8 activations calibrated on ``calib=``, by default
the checkpoint's own training cache). It is checked against its fp32 export on held-out scans
(the cache's test split, and the held-out world's scans): the same category on at least 99 %
of them, or nothing is written and the refusal names the scans that changed, with fp32's and
int8's answers.
"""

from __future__ import annotations

import contextlib
import io

from .core.cli import parse_key_values, run_tool, truthy
from .deploy.onnx import export_checkpoint

USAGE = __doc__.strip() + """
  optional: opset=18 check=true trust_checkpoint=false (true: unpickle a checkpoint that wants
  more than our own types, which runs its code)
  quantize=none|int8 calib=<cache folder, or scan files: a file, folder or glob> (default: the
  checkpoint's training cache) calib_n=256 (calibration scans) probe=<labels csv> (labelled real
  scans on which int8 is compared with fp32 too; reported) fp32_layers=<conv1,...,classifier, or
  none> (layers left in fp32; default: the recipe's, docs/robot.md)
  int8 is written where it keeps fp32's category on 99 % of the held-out scans: the fold's test
  scans and, check_world=true (default), the held-out world's (never trained on: at the
  checkpoint's preset, at most quick's 1,200; simulated into its cache folder on first use)
  check=false: nothing compared, written with a warning and metadata checked=false"""


def fp32_layers(text: str | None) -> tuple[str, ...] | None:
    """``fp32_layers=conv1,classifier`` (``none``: every layer int8; unset: the recipe's)."""
    if text is None:
        return None
    return () if text.strip().lower() == "none" else tuple(p.strip() for p in text.split(",") if p.strip())


def main(argv: list[str] | None = None) -> int:
    import sys

    from .deploy.quantize import describe_changes

    args = parse_key_values(sys.argv[1:] if argv is None else argv, ("ckpt", "out"),
                            {"opset": "18", "check": "true", "trust_checkpoint": "false",
                             "quantize": "none", "calib": None, "calib_n": "256", "probe": None,
                             "fp32_layers": None, "check_world": "true"},
                            USAGE)
    # ONNX Runtime's calibration prints its progress to stdout: kept out of this command's own
    with contextlib.redirect_stdout(io.StringIO()):
        report = export_checkpoint(args["ckpt"], args["out"], args["quantize"],
                                   truthy(args["check"], "check"), args["probe"], args["calib"],
                                   int(args["calib_n"]), int(args["opset"]),
                                   truthy(args["trust_checkpoint"], "trust_checkpoint"),
                                   fp32_layers(args["fp32_layers"]),
                                   truthy(args["check_world"], "check_world"))
    hp = report["hp"]
    checked = (f"checked in ONNX Runtime on {len(report['checked_on'])} scans: probabilities "
               f"within {report['max_abs_diff']:.1e} of PyTorch's" if report["max_abs_diff"] is not None
               else "not checked (check=false)")
    print(f"{args['out']}: {hp['model_name']} on {hp.get('modality')}, {checked}")
    if "int8" in report:
        a = report["int8"]
        print(f"  int8 ({report['quantization']}), calibrated on {a['calibration']}: "
              f"fp32's category on {a['same_category']:.1%} "
              f"of {a['n']}, probabilities within {a['max_prob_diff']:.3f} (mean {a['mean_prob_diff']:.4f})"
              + (f"; right on {a['int8_accuracy']:.1%} (fp32 {a['fp32_accuracy']:.1%})"
                 if "int8_accuracy" in a else ""))
        if "parts" in a:
            print("  " + "; ".join(f"{name}: {part['same_category']:.2%} of {part['n']}"
                                   for name, part in a["parts"].items()))
        if a["changed"]:
            print(f"  changed: {describe_changes(a)}")
        if "probe" in a:
            p = a["probe"]
            print(f"  probe ({p['n']} labelled scans): fp32 right on {round(p['fp32_accuracy'] * p['n'])}, "
                  f"int8 on {round(p['int8_accuracy'] * p['n'])}; fp32's category on "
                  f"{p['same_category']:.0%}" + (f"; lost: {', '.join(p['lost'])}" if p["lost"] else ""))
    elif report["int8_written"]:
        print("  int8, not checked against fp32 (check=false)")
    return 0


def cli() -> None:
    """The console script."""
    run_tool(main)


if __name__ == "__main__":
    cli()

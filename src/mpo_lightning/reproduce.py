"""``python -m mpo_lightning.reproduce table3 [--quick] [--outputs DIR] [--data NAME]
[--data-root DIR] [-- OVERRIDES]``: every run a paper table needs, in dependency order, then
the table. Finished runs are skipped and killed ones resume (see ``train``); a failed sweep
does not stop the others, and its folds show in the table as missing."""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

from .core.cli import parse_range
from .paper.tables import write_tables

# The quick profile: the same table on a 2-core CPU in under 30 minutes. It is not the paper's
# protocol, and the table's title says so.
QUICK_DATA = ["data.preset=quick"]
QUICK_MODEL = ["model.width=0.125"]
QUICK_TRAIN = ["trainer.max_epochs=5", "optim.lr=1e-3", "callbacks.rotation.step_deg=90"]
QUICK_TITLE = ("QUICK profile — synthetic MPO `quick` preset (20 scans per set), model.width=0.125, "
               "at most 5 epochs, SGD lr 1e-3: a smoke test of the whole pipeline, not the paper's "
               "protocol")

SWEEPS = {
    # (overrides, takes model.width)
    "table3": [
        (["model=vgg", "data.modality=depth"], True),
        (["model=vgg_hcc_rwmp", "data.modality=reflectance"], True),
        (["model=early_fusion,late_fusion"], True),
        (["model=softmax_average,adaptive_fusion"], False),  # members: the two sweeps above
    ],
    "unimodal": [
        (["model=vgg,vgg_rwmp,vgg_hcc,vgg_hcc_rwmp,resnet20", "data.modality=depth,reflectance"], True),
    ],
}


def run(table: str, outputs: Path, quick: bool, data: str, data_root: str | None, folds: str,
        extra: list[str]) -> int:
    experiment = f"{table}_quick" if quick else table
    common = [f"experiment={experiment}", f"paths.output_root={outputs}", f"data={data}",
              f"fold={folds}", *([f"data.root={data_root}"] if data_root else []),
              *(QUICK_DATA + QUICK_TRAIN if quick and data == "synthetic" else
                QUICK_TRAIN if quick else [])]
    failed = 0
    for overrides, has_width in SWEEPS[table]:
        cmd = [sys.executable, "-m", "mpo_lightning.train", "-m", *common, *overrides,
               *(QUICK_MODEL if quick and has_width else []), *extra]
        print("$", " ".join(cmd[1:]), flush=True)
        rc = subprocess.call(cmd)
        if rc:
            print(f"sweep failed (exit {rc}): its failed folds show as missing", flush=True)
            failed += 1
    if table == "unimodal":
        from .paper import baselines

        preset = "quick" if quick else "small"
        for x in extra:  # a data.preset override applies to the baselines too
            if x.startswith("data.preset="):
                preset = x.split("=", 1)[1]
        cache_path = None
        if data != "synthetic":  # the same ingested cache as the CNN runs
            from .data.datamodule import MPODataModule

            dm = MPODataModule(source="scans", root=data_root, cache_dir="data/cache")
            dm.prepare_data()
            cache_path = dm.cache_path
        baselines.run(outputs, experiment, preset, parse_range(folds), Path("data/cache"),
                      cache_path=cache_path)
    n = len(parse_range(folds))
    title = QUICK_TITLE if quick else f"{table}: {data} data, {n} folds"
    write_tables(outputs / experiment, table, outputs / experiment, title, n_folds=n)
    return 1 if failed else 0


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    extra = argv[argv.index("--") + 1:] if "--" in argv else []
    argv = argv[: argv.index("--")] if "--" in argv else argv
    ap = argparse.ArgumentParser(prog="python -m mpo_lightning.reproduce", description=__doc__)
    ap.add_argument("table", choices=list(SWEEPS))
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--outputs", type=Path, default=Path("outputs"))
    ap.add_argument("--data", default="synthetic")
    ap.add_argument("--data-root")
    ap.add_argument("--folds", default="0..9")
    args = ap.parse_args(argv)
    return run(args.table, args.outputs, args.quick, args.data, args.data_root, args.folds, extra)


if __name__ == "__main__":
    sys.exit(main())

"""The adaptive fusion's gate, measured (issue 54): for each fold, what the gate trains on
(``model.gate_data``, ``gate_folds``, ``gate_views``) and what else might help it generalise
(an entropy term, a temperature, dropping one member's features, the members' typicality,
extra views of the gate's scans corrupted so that one member may fail: ``MODE:2:V:NAME``,
``CORRUPTIONS``; what the gate reads, ``--gate-input``; its weights shrunk out of training,
``--shrink``; the lean and the shrink act out of training, so one fit is scored at every
value of both), each fitted as ``train``
fits it (Lightning, the quick profile's schedule) over several seeds and scored on the fold's
test scans: accuracy, the AUROC of w_reflectance where exactly one member is right, and the
members' and softmax average's accuracy beside it. Choose on a development world
(``--sim-seed 1``), never on the tabled one. Usage:

    python scripts/gate_study.py --root DIR --sim-seed 1 --folds 0..4 --out gate_study.json

``DIR`` holds the members as ``reproduce table3 --quick`` writes them
(``DIR/table3_quick/{vgg/depth,vgg_hcc_rwmp/reflectance}/fold=K/checkpoints/best.ckpt``;
``--experiment-name`` for another folder than ``table3_quick``, e.g. members trained with
``data.val_split=set`` for gate data ``val``, passing that override after the options);
out-of-fold probabilities are kept in ``DIR/gate_study/`` and reused.
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from pathlib import Path

import lightning as L
import numpy as np
import torch

from mpo_lightning.callbacks.gate import gate_auroc, typicality_diagnosis
from mpo_lightning.core.cli import parse_range
from mpo_lightning.models import load_member
from mpo_lightning.models.gate_data import (
    GateDataModule,
    GateInputs,
    gate_datamodule,
    member_outputs,
)
from mpo_lightning.models.module import PlaceClassifier
from mpo_lightning.models.zoo.fusion import AdaptiveFusion
from mpo_lightning.runs.config import compose_train, datamodule

# corruptions of the gate's extra views (a data.augment spec, drawn per scan; fixed before any
# was measured): scans the members never fitted, on which one of them may fail
CORRUPTIONS = {"scale": {"depth_scale": [0.7, 1.4]},
               "drop": {"ray_drop": 0.3},
               "gain": {"intensity_gain": [0.5, 2.0]},
               "all": {"depth_scale": [0.7, 1.4], "ray_drop": 0.3, "intensity_gain": [0.5, 2.0],
                       "range_cut": [0.4, 1.0]}}

# gate variants beyond the data: name -> (model.gate_prior, temperature, member dropout,
# model.gate_typicality)
REGULARISERS = {"plain": (0.0, 1.0, 0.0, 0.0), "temp4": (0.0, 4.0, 0.0, 0.0),
                "drop0.25": (0.0, 1.0, 0.25, 0.0),
                **{f"entropy{w:g}": (w, 1.0, 0.0, 0.0) for w in (0.05, 0.1, 0.2, 0.3, 0.5, 1.0, 2.0)},
                **{f"typ{b:g}": (0.0, 1.0, 0.0, b) for b in (0.5, 1.0, 2.0, 4.0)},
                **{f"entropy0.05+typ{b:g}": (0.05, 1.0, 0.0, b) for b in (0.5, 1.0, 2.0, 4.0)}}


class Variant(AdaptiveFusion):
    """The gate with a temperature on its logits and, in training, one member's features
    dropped (zeroed) at random per scan."""

    temperature, member_dropout = 1.0, 0.0

    def set_variant(self, temperature: float, member_dropout: float):
        self.temperature, self.member_dropout = temperature, member_dropout

    def _gate(self, fd5, fr5, pd, pr):
        if not (self.training and self.member_dropout):
            f = self.gate_features(fd5, fr5, pd, pr)
        else:
            if self.gate_input != "pool5":
                raise SystemExit("member dropout: pool5 gates only")
            fd, fr = torch.flatten(fd5.detach(), 1).float(), torch.flatten(fr5.detach(), 1).float()
            drop = torch.rand(len(fd), device=fd.device) < self.member_dropout
            which = torch.rand(len(fd), device=fd.device) < 0.5
            f = torch.cat([fd * ~(drop & which)[:, None], fr * ~(drop & ~which)[:, None]], 1)
        return self.shrink(self.lean(self.gate(f) / self.temperature, fd5, fr5).softmax(-1))


def fit_gate(net: Variant, gate_dm, cfg, entropy: float, seed: int) -> None:
    torch.manual_seed(seed)
    for m in net.gate:
        if hasattr(m, "reset_parameters"):
            m.reset_parameters()
    net.gate_prior = entropy  # the model's own pull to even weights (model.gate_prior)
    net.train()
    module = PlaceClassifier(net, **cfg.optim, model_name="adaptive_fusion", modality="both",
                             in_channels=2)
    trainer = L.Trainer(max_epochs=int(cfg.trainer.max_epochs), logger=False,
                        enable_checkpointing=False, enable_model_summary=False,
                        enable_progress_bar=False, num_sanity_val_steps=0, limit_val_batches=0,
                        precision="32-true", deterministic=True, accelerator="cpu", devices=1)
    trainer.fit(module, datamodule=gate_dm)


@torch.no_grad()
def score(net, test: GateInputs, y: torch.Tensor) -> dict:
    net.eval()
    logp = net(test)
    w_r = net.last_weights[:, 1]
    return {"acc": float((logp.argmax(1) == y).float().mean()),
            "auroc": gate_auroc(w_r, test.p_depth, test.p_reflectance, y),
            "w_reflectance": float(w_r.mean())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", required=True, type=Path)
    ap.add_argument("--sim-seed", type=int, default=1)
    ap.add_argument("--folds", default="0..4", help="e.g. 0..4 or 1,3,4")
    ap.add_argument("--data", default="train:2:1,oof:2:1",
                    help="gate data variants: MODE[:FOLDS:VIEWS], comma-separated, or "
                    "MODE:2:VIEWS:CORRUPTION (views 2.. corrupted: " + ", ".join(CORRUPTIONS) + ")")
    ap.add_argument("--regularisers", default=",".join(REGULARISERS))
    ap.add_argument("--gate-input", default="pool5",
                    help="model.gate_input of the corrupted-view variants, comma-separated "
                    "(keys of inputs other than pool5 end in @INPUT)")
    ap.add_argument("--experiment-name", default="table3_quick",
                    help="where under ROOT the members are (members trained with "
                    "data.val_split=set for gate data val: pass that override too)")
    ap.add_argument("--shrink", default="1",
                    help="model.gate_shrink values each fitted gate is scored at, comma-separated "
                    "(keys of values other than 1 end in /shrinkL)")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("overrides", nargs="*", help="train config overrides after the profile's")
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    logging.getLogger("lightning.pytorch").setLevel(logging.WARNING)
    results = json.loads(args.out.read_text()) if args.out.is_file() else {}
    for fold in parse_range(args.folds):
        overrides = ["experiment=quick", f"experiment_name={args.experiment_name}", "data=synthetic",
                     f"paths.output_root={args.root}", f"data.sim_seed={args.sim_seed}",
                     "model=adaptive_fusion", f"fold={fold}", "trainer.precision=32-true",
                     *args.overrides]
        cfg = compose_train(overrides)
        dm = datamodule(cfg)
        dm.prepare_data()
        dm.setup("fit")
        members = {m: {**dict(cfg.model.members[m]), "fold": fold} for m in ("depth", "reflectance")}
        x_test, y_test = dm.tensors("test")
        row = results.setdefault(str(fold), {})
        nets = [load_member(members[m], m) for m in ("depth", "reflectance")]
        test = member_outputs(Variant(*nets), x_test, 256)
        right = {m: p.argmax(1) == y_test for m, p in (("depth", test.p_depth),
                                                       ("reflectance", test.p_reflectance))}
        average = (test.p_depth + test.p_reflectance).argmax(1) == y_test
        row["members"] = {**{m: float(r.float().mean()) for m, r in right.items()},
                          "softmax_average": float(average.float().mean()),
                          "one_right": float((right["depth"] ^ right["reflectance"]).float().mean())}
        specs = [(spec.split(":") + ["2", "1"])[:3] for spec in args.data.split(",")
                 if spec.count(":") < 3]
        for spec in args.data.split(","):
            if spec.count(":") == 3:  # its views after the first corrupted (model.gate_corrupt)
                mode, _, v, corruption = spec.split(":")
                start = time.perf_counter()
                # built by a gate with the lean, so that val's data carries its reference
                gate_dm = gate_datamodule(Variant(*nets, gate_data=mode, gate_views=int(v),
                                                  gate_corrupt=CORRUPTIONS[corruption],
                                                  gate_typicality=1.0),
                                          dm, members, None, {}, seed=0)
                built = time.perf_counter() - start
                c = gate_dm.info["corrupted_views"]
                print(f"fold {fold} {spec}: corrupted views depth {c['depth']['acc'] * 100:.1f} %, "
                      f"reflectance {c['reflectance']['acc'] * 100:.1f} %, exactly one right "
                      f"{c['one_right'] * 100:.1f} % ({built:.0f} s)", flush=True)
                for gate_input in args.gate_input.split(","):
                    # the lean's statistics (each variant sets its beta); read as input instead
                    lean = 0.0 if gate_input == "probs+typicality" else 1.0
                    net = Variant(*nets, gate_data=mode, gate_views=int(v),
                                  gate_corrupt=CORRUPTIONS[corruption], gate_typicality=lean,
                                  gate_input=gate_input)
                    net.fit_typicality(*gate_dm.reference)
                    key = spec if gate_input == "pool5" else f"{spec}@{gate_input}"
                    run_variants(args, net, gate_dm, cfg, test, y_test, row, key, built, fold)
        for mode, k in dict.fromkeys((m, k) for m, k, _ in specs):
            # built once with the most views; view v of a scan is the same for any count
            most = max(int(v) for m, kk, v in specs if (m, kk) == (mode, k))
            net = Variant(*nets, gate_data=mode, gate_folds=int(k), gate_views=most,
                          gate_typicality=1.0)  # the lean's stats; each variant sets its beta
            start = time.perf_counter()
            cache = args.root / "gate_study" / f"seed{args.sim_seed}" / f"fold{fold}" / f"{mode}K{k}V{most}"
            sub = {"accelerator": "cpu", "devices": 1, "precision": "32-true",
                   "deterministic": True, "benchmark": True}
            full = gate_datamodule(net, dm, members, cache, sub, seed=0)
            built = time.perf_counter() - start
            n = full.info["scans"]
            net.fit_typicality(*full.reference)
            s = net.typicality_scores(test.depth, test.reflectance)
            diag = typicality_diagnosis(s, test.p_depth, test.p_reflectance, y_test)
            row[f"typicality/{mode}:{k}"] = diag
            print(f"fold {fold} typicality ({mode}): " + ", ".join(
                f"{m} mean {v['mean']:.2f}, AUROC for wrong {v['auroc_wrong']}"
                for m, v in diag.items()), flush=True)
            for v in sorted({int(v) for m, kk, v in specs if (m, kk) == (mode, k)}):
                gate_dm = GateDataModule(dm, GateInputs(*(t[:v * n] for t in full.inputs)),
                                         full.y[:v * n], full.batch_size, full.info, full.reference)
                run_variants(args, net, gate_dm, cfg, test, y_test, row, f"{mode}:{k}:{v}", built, fold)
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(results, indent=1))
    summarise(results)


def run_variants(args, net, gate_dm, cfg, test, y_test, row, spec, built, fold) -> None:
    names = args.regularisers.split(",")
    shrinks = [float(x) for x in args.shrink.split(",")]
    # the lean (beta) and the shrink act out of training only: the variants that differ in
    # nothing else share their fits, each fit scored at every beta and shrink
    fits = {}
    for name in names:
        fits.setdefault(REGULARISERS[name][:3], []).append(name)
    for (entropy, temperature, dropout), group in fits.items():
        net.set_variant(temperature, dropout)
        runs = {(name, lam): [] for name in group for lam in shrinks}
        for s in range(args.seeds):
            fit_gate(net, gate_dm, cfg, entropy, seed=s)
            for name in group:
                net.gate_typicality = REGULARISERS[name][3]
                for lam in shrinks:
                    net.gate_shrink = lam
                    runs[name, lam].append(score(net, test, y_test))
            net.gate_shrink = 1.0
        for (name, lam), scores in runs.items():
            key = f"{spec}/{name}" + ("" if lam == 1 else f"/shrink{lam:g}")
            row[key] = {"runs": scores, "built_s": round(built, 1),
                        "gate_train": gate_dm.info["train"]}
            report(row, key, fold, built)


def report(row, key, fold, built) -> None:
    runs = row[key]["runs"]
    aurocs = [r["auroc"] for r in runs if r["auroc"] is not None]
    print(f"fold {fold} {key:24s} acc {np.mean([r['acc'] for r in runs]) * 100:6.2f} "
          f"auroc {np.mean(aurocs) if aurocs else float('nan'):.3f} "
          f"w_r {np.mean([r['w_reflectance'] for r in runs]):.2f}  "
          f"(members {row['members']['depth'] * 100:.1f} / "
          f"{row['members']['reflectance'] * 100:.1f}, average "
          f"{row['members']['softmax_average'] * 100:.1f}; data {built:.0f} s)",
          flush=True)


def summarise(results: dict) -> None:
    keys = sorted({k for row in results.values() for k in row
                   if k != "members" and not k.startswith("typicality/")})
    print(f"\n{'variant':28s} {'acc':>7s} {'auroc':>6s} {'w_r':>5s}  folds")
    ref = {m: np.mean([row["members"][m] for row in results.values()]) * 100
           for m in ("depth", "reflectance", "softmax_average")}
    for key in keys:
        rows = [row[key] for row in results.values() if key in row]
        acc = np.mean([r["acc"] for row in rows for r in row["runs"]]) * 100
        au = [r["auroc"] for row in rows for r in row["runs"] if r["auroc"] is not None]
        w = np.mean([r["w_reflectance"] for row in rows for r in row["runs"]])
        print(f"{key:28s} {acc:7.2f} {np.mean(au) if au else float('nan'):6.3f} {w:5.2f}  {len(rows)}")
    print("members: depth {:.2f}, reflectance {:.2f}, softmax average {:.2f}".format(*ref.values()))


if __name__ == "__main__":
    main()

"""`reproduce figures`: the paper's result figures from the uni-modal table's runs."""

import json

import numpy as np
import pytest
import torch

from mpo_lightning.models import create
from mpo_lightning.paper.figures import ANGLES, periodicity, rotation_accuracy
from tests.helpers import NO_TEST_FIGURES, run_train


def test_rotation_sweep_has_96_angles_and_agrees_with_rolling_by_hand():
    torch.manual_seed(0)
    net = create("vgg", width=0.125, num_classes=6).eval()
    x, y = torch.rand(10, 1, 32, 384), torch.randint(0, 6, (10,))
    angle, acc = rotation_accuracy(net, x, y, batch=4)
    assert len(angle) == ANGLES + 1 >= 97 and angle[-1] == 360 and acc[-1] == acc[0]
    assert np.allclose(np.diff(angle), 3.75)
    with torch.inference_mode():  # 90 deg = 96 columns to the right
        by_hand = 100.0 * float((net(torch.roll(x, 96, -1)).argmax(1) == y).float().mean())
    assert acc[24] == pytest.approx(by_hand)


def test_periodicity_tells_a_30_degree_ripple_from_a_drift():
    angle = np.arange(0, 360.01, 3.75)
    ripple = 90 + np.where((angle % 30) < 15, 1.0, -1.0)  # repeats every 30 deg, peak to peak 2
    r = periodicity(angle, ripple)
    assert r["share"] == pytest.approx(1.0) and r["ripple_pp"] == pytest.approx(2.0) and r["off_pp"] < 1e-9
    drift = ripple + 2 * np.cos(np.radians(angle))  # a once-a-turn drift on top: not periodic
    d = periodicity(angle, drift)
    assert d["share"] < 0.5 and d["off_pp"] == pytest.approx(2.0, abs=0.05)
    with pytest.raises(ValueError, match="do not divide"):
        periodicity(np.arange(0, 360, 7.0), np.zeros(52))


@pytest.mark.e2e
def test_figures_from_the_runs_of_one_tiny_fold(cache_dir, tmp_path):
    from mpo_lightning.paper.figures import confusion_sum, make

    # the runs the figures need most (the paper's pair, both modalities); the others are
    # drawn when present
    r = run_train("experiment_name=unimodal_quick", "model=vgg,vgg_hcc_rwmp",
                  "data.modality=depth", *NO_TEST_FIGURES,
                  cache_dir=cache_dir, output_root=tmp_path, multirun=True, timeout=600)
    assert r.returncode == 0, (r.stdout + r.stderr)[-3000:]
    runs, out = tmp_path / "unimodal_quick", tmp_path / "figures"
    make(runs, out)
    for name in ("confusion", "rotation", "gradcam_rotation", "gradcam_average_depth", "examples"):
        assert (out / f"{name}.png").stat().st_size > 5000 and (out / f"{name}.pdf").is_file(), name
    rotation = json.loads((out / "rotation.json").read_text())
    assert len(rotation) == 2 and all(len(c["angle"]) >= 96 for c in rotation.values())
    assert all(set(c["periodic_30deg"]) == {"share", "ripple_pp", "off_pp"} for c in rotation.values())
    # vgg_hcc_rwmp is invariant to shifts of one pool5 column: its curve repeats every 30 deg
    assert rotation["vgg_hcc_rwmp/depth"]["periodic_30deg"]["off_pp"] < 1e-6
    # the summed confusion matrix holds every test scan of every fold
    n_test = json.loads((runs / "vgg" / "depth" / "fold=0" / "metrics.json").read_text())["n_test"]
    counts, folds = confusion_sum(runs, "vgg", "depth")
    assert folds == 1 and counts.sum() == n_test
    # from a results ledger (metrics.json only): the figures of metrics and data are drawn,
    # the ones that need the weights are listed as not drawn
    from mpo_lightning.runs.ledger import keep

    keep(tmp_path / "unimodal_quick", tmp_path / "ledger" / "unimodal_quick")
    ledger_out = tmp_path / "ledger_figures"
    make(tmp_path / "ledger" / "unimodal_quick", ledger_out)
    assert sorted(p.stem for p in ledger_out.glob("*.png")) == ["confusion", "examples"]
    assert (ledger_out / "confusion.png").stat().st_size > 5000
    readme = (ledger_out / "README.md").read_text()
    assert readme.count("not drawn: it needs the runs' checkpoints") == 3
    assert "](rotation.png)" not in readme and "](confusion.png)" in readme
    # a category the model gets right has a non-zero average, or the figure says why not
    summary = json.loads((out / "gradcam_average_depth.json").read_text())
    for entry in summary.values():
        if entry["correct"] and entry["relu_max"][""] <= 1e-3:
            assert entry["signed_positive_share"][""] == 0
    readme = (out / "README.md").read_text()
    assert readme.count("Paper: *") == 5 and "![rotation](rotation.png)" in readme
    # the sweeps are kept beside the runs and reused
    kept = {p: p.stat().st_mtime_ns for p in runs.rglob("rotation_fine.csv")}
    assert len(kept) == 2
    make(runs, out)
    assert {p: p.stat().st_mtime_ns for p in runs.rglob("rotation_fine.csv")} == kept


def test_reproduce_figures_plans_the_unimodal_runs(tmp_path, monkeypatch, capsys):
    from mpo_lightning import reproduce

    monkeypatch.setattr(reproduce, "estimate", lambda runs: 0.0)  # the plan, not its timing
    assert reproduce.run("figures", tmp_path, True, "synthetic", None, "0", [], plan_only=True) == 0
    out = capsys.readouterr().out
    assert "plan: unimodal (quick profile), 1 sweeps, 10 runs over folds 0; 0 already done" in out

"""`reproduce figures`: the paper's result figures from the uni-modal table's runs."""

import json

import numpy as np
import pytest
import torch

from mpo_lightning import CATEGORIES
from mpo_lightning.models import create
from mpo_lightning.paper.figures import ANGLES, periodicity, rotation_accuracy
from tests.helpers import NO_TEST_FIGURES, run_train, tiny_config, untimed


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


@pytest.mark.parametrize("name", ["vgg_hcc", "vgg_hcc_rwmp", "vgg"])
def test_the_sweeps_shortcut_for_circular_models_equals_the_full_sweep(name):
    """HCC: the trunk once per shift modulo 32, pool5 rolled for the rest (RWMP: not even
    that); the full sweep rolls the input at every angle. Both must give the same counts."""
    from mpo_lightning.callbacks.rotation import shift_correct
    from mpo_lightning.models.shifts import circular_period, trunk_passes

    torch.manual_seed(0)
    net = create(name, width=0.125, num_classes=6).eval()
    x, y = torch.rand(12, 1, 32, 384), torch.randint(0, 6, (12,))
    shifts = list(range(0, 384, 4))
    passes = []
    hook = net.features.register_forward_hook(lambda *_: passes.append(1))
    with torch.inference_mode():
        fast = shift_correct(net, x, y, shifts)
    hook.remove()
    # what the plan's estimate counts: 96 passes, or 8 (one per residue mod 32) with HCC
    assert [(net, len(passes))] == trunk_passes(net, shifts, 384)
    assert len(passes) == (8 if name.startswith("vgg_hcc") else 96)
    with torch.inference_mode():
        full = torch.stack([(net(torch.roll(x, s, -1)).argmax(1) == y).sum() for s in shifts]).float()
    torch.testing.assert_close(fast, full)
    assert (circular_period(net) == 32) == name.startswith("vgg_hcc")
    if name == "vgg_hcc_rwmp":  # exactly periodic: every 30 deg (32 columns) the same
        assert torch.equal(fast.reshape(12, 8), fast[:8].expand(12, 8))


@pytest.mark.parametrize("fusion", ["softmax_average", "adaptive_fusion"])
def test_a_member_fusions_sweep_shifts_each_member_its_own_way(fusion):
    """The HCC + RWMP member's trunk runs once per residue modulo 32, the baseline's once a
    shift; the counts are the full sweep's, which rolls the input through the whole fusion."""
    from mpo_lightning.callbacks.rotation import shift_correct
    from mpo_lightning.models import model_spec
    from mpo_lightning.models.shifts import trunk_passes

    torch.manual_seed(0)
    d, r = create("vgg", width=0.125).eval(), create("vgg_hcc_rwmp", width=0.125).eval()
    net = model_spec(fusion).builder(d, r).eval()
    x, y = torch.rand(12, 2, 32, 384), torch.randint(0, 6, (12,))
    shifts = list(range(0, 384, 4))
    passes = {"depth": 0, "reflectance": 0}
    for name, m in (("depth", d), ("reflectance", r)):
        m.features.register_forward_hook(lambda *_, name=name: passes.__setitem__(name, passes[name] + 1))
    with torch.inference_mode():
        fast = shift_correct(net, x, y, shifts)
        assert passes == {"depth": 96, "reflectance": 8}
        assert trunk_passes(net, shifts, 384) == [(d, 96), (r, 8)]
        full = torch.stack([(net(torch.roll(x, s, -1)).argmax(1) == y).sum() for s in shifts]).float()
    torch.testing.assert_close(fast, full)


def test_resnet20_with_hcc_has_no_circular_period():
    """Its strided convolutions and global pool move no pool5 column by a whole shift: its
    sweep must run the trunk at every shift."""
    from mpo_lightning.models.shifts import circular_period

    assert circular_period(create("resnet20", hcc=True, width=0.25)) is None


def _kept_without_checkpoints(runs, ledger):
    from mpo_lightning.runs.ledger import keep

    keep(runs, ledger / runs.name)
    assert not list(ledger.rglob("*.ckpt"))
    return ledger / runs.name


@pytest.mark.e2e
def test_every_figure_from_a_ledger_of_one_tiny_fold(cache_dir, tmp_path, caplog):
    from mpo_lightning.paper.figures import confusion_sum, make
    from mpo_lightning.train import train
    from mpo_lightning.viz.gradcam import class_averages, from_json, upsampled

    # the runs the figures need most (the paper's pair), with the figures' data written at
    # test as the quick profile writes it; and one run without it (to be named)
    r = run_train("experiment_name=unimodal_quick", "model=vgg,vgg_hcc_rwmp", "data.modality=depth",
                  "callbacks.rotation.step_deg=3.75", cache_dir=cache_dir, output_root=tmp_path,
                  multirun=True, timeout=600)
    assert r.returncode == 0, (r.stdout + r.stderr)[-3000:]
    train(tiny_config("experiment_name=unimodal_quick", "model=vgg_hcc", "data.modality=depth",
                      *NO_TEST_FIGURES, cache_dir=cache_dir, output_root=tmp_path))  # in this process
    runs = tmp_path / "unimodal_quick"
    for model in ("vgg", "vgg_hcc_rwmp"):  # the rotation data: 96 angles (and 360) per run
        m = json.loads((runs / model / "depth" / "fold=0" / "metrics.json").read_text())
        assert len(m["rotation"]["angle"]) == ANGLES + 1 and m["rotation"]["angle"][1] == 3.75
        assert set(m["rotation"]["periodic_30deg"]) == {"share", "ripple_pp", "off_pp"}
    ledger = _kept_without_checkpoints(runs, tmp_path / "results")
    kept = sorted(p.parent.parent.parent.name for p in ledger.rglob("gradcam.json"))
    assert kept == ["vgg", "vgg_hcc_rwmp"]
    for run in runs.rglob("checkpoints"):  # nowhere a checkpoint: not even beside the runs
        for ckpt in run.glob("*.ckpt"):
            ckpt.unlink()
    out = tmp_path / "figures"
    with caplog.at_level("WARNING"):
        make(ledger, out)
    for name in ("confusion", "rotation", "gradcam_rotation", "gradcam_average_depth", "examples"):
        assert (out / f"{name}.png").stat().st_size > 5000 and (out / f"{name}.pdf").is_file(), name
    # the run without figure data is named, with what it is needed for
    named = [rec.getMessage() for rec in caplog.records if "vgg_hcc/depth fold 0" in rec.getMessage()]
    assert any("rotation" in m and "96-angle" in m for m in named), named
    readme = (out / "README.md").read_text()
    assert readme.count("Paper: *") == 5 and "not drawn" not in readme
    assert "Left out: 1 runs that lack a 96-angle rotation curve" in readme
    # the figures' numbers are what the ledger's files give
    rotation = json.loads((out / "rotation.json").read_text())
    assert set(rotation) == {"vgg/depth", "vgg_hcc_rwmp/depth"}
    for key, curve in rotation.items():
        m = json.loads((ledger / key / "fold=0" / "metrics.json").read_text())
        assert curve["mean"] == pytest.approx(m["rotation"]["accuracy"]) and curve["folds"] == 1
    # vgg_hcc_rwmp is invariant to shifts of one pool5 column: its curve repeats every 30 deg
    assert rotation["vgg_hcc_rwmp/depth"]["periodic_30deg"]["off_pp"] < 1e-6
    counts, folds = confusion_sum(ledger, "vgg", "depth")
    confusion = json.loads((out / "confusion.json").read_text())
    assert confusion["vgg/depth"]["counts"] == counts.tolist() and counts.sum() == 24 and folds == 1
    summary = json.loads((out / "gradcam_average_depth.json").read_text())
    for model in ("vgg", "vgg_hcc_rwmp"):
        g = json.loads((ledger / model / "depth" / "fold=0" / "gradcam.json").read_text())
        assert np.asarray(g["relu_sum"][""]).shape == (6, 1, 12)  # pool5's resolution
        _, _, ours = class_averages(upsampled(from_json(g), (32, 384)), list(g["classes"]))
        for c, name in enumerate(g["classes"]):
            entry = summary[f"{model}/{name}"]
            assert entry["correct"] == g["counts"][c]
            assert entry["relu_max"][""] == pytest.approx(ours[name]["relu_max"][""])
            # a category the model gets right has a non-zero average, or the figure says why
            if entry["correct"] and entry["relu_max"][""] <= 1e-3:
                assert entry["signed_positive_share"][""] == 0
                assert f"{name}, {model}" in readme or "zero ReLU'd averages" in readme
    assert len(json.loads((out / "gradcam_rotation.json").read_text())) == 4  # 2 scans x 2 models
    examples = json.loads((out / "examples.json").read_text())  # which scans the examples show
    assert examples["folds"] == [0] and sorted(examples["scans"]) == sorted(CATEGORIES)


def test_reproduce_figures_plans_the_unimodal_runs(tmp_path, monkeypatch, capsys):
    from mpo_lightning import reproduce

    monkeypatch.setattr(reproduce, "estimate", untimed)  # the plan, not its timing
    assert reproduce.run("figures", tmp_path, True, "synthetic", None, "0", [], plan_only=True) == 0
    out = capsys.readouterr().out
    assert "plan: unimodal (quick profile), 1 sweeps, 10 runs over folds 0; 0 already done" in out

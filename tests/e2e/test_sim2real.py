"""Sim-to-real: scoring a model on labelled real scans (``predict labels=``), each read with
its own sensor."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from mpo_lightning import CATEGORIES
from mpo_lightning.core.errors import ConfigError, ScanError
from tests.conftest import REPO, real_file

CKPT = REPO / "tests" / "fixtures" / "vgg_w0.0625_e9bf703.ckpt"


@pytest.fixture(scope="module")
def labelled(tmp_path_factory):
    """Six simulated scans written as .pcd, one per category, and a labels CSV naming them
    with paths relative to it (two labelled wrongly on purpose: their rows can't be correct)."""
    from mpo_lightning.data.synthetic.generate import write_pcd
    from mpo_lightning.data.synthetic.simulator import simulate_scan

    root = tmp_path_factory.mktemp("labelled")
    (root / "scans").mkdir()
    rows = []
    for i, c in enumerate(CATEGORIES):
        write_pcd(root / "scans" / f"{c}.pcd", simulate_scan(c, 0, i))
        rows.append((f"scans/{c}.pcd", c))
    (root / "labels.csv").write_text("file,category\n" + "".join(f"{f},{c}\n" for f, c in rows))
    return root


def _predict(*args: str):
    from mpo_lightning.predict import predict

    return predict([f"ckpt={CKPT}", "precision=32", *args])


def test_labels_score_the_model_and_each_row_says_whether_it_is_right(labelled, tmp_path, capsys):
    out = tmp_path / "eval.csv"
    rows = _predict(f"labels={labelled / 'labels.csv'}", f"out={out}")  # input: the CSV's files
    written = list(csv.DictReader(out.open()))
    assert len(written) == 6 and list(written[0])[:4] == ["file", "category", "label", "correct"]
    assert [r["label"] for r in written] == list(CATEGORIES)
    for r in written:
        assert r["correct"] == str(int(r["category"] == r["label"]))
    n_right = sum(r["category"] == r["label"] for r in rows)
    p_true = np.mean([float(r[f"p_{r['label']}"]) for r in written])
    printed = capsys.readouterr().out
    assert f"accuracy {n_right}/6 ({100 * n_right / 6:.1f} %); mean p(true) {p_true:.3f}" in printed
    # the confusion matrix: one row per true category, its counts summing to one scan each
    matrix = [p for p in map(str.split, printed.splitlines())
              if len(p) == 7 and p[0] in CATEGORIES and p[1].isdigit()]
    assert [m[0] for m in matrix] == list(CATEGORIES)
    assert all(sum(map(int, m[1:])) == 1 for m in matrix)
    for m, r in zip(matrix, written):  # the 1 sits in the predicted category's column
        assert int(m[1 + CATEGORIES.index(r["category"])]) == 1


def test_an_input_the_labels_do_not_name_is_predicted_but_not_scored(labelled, tmp_path, capsys):
    extra = tmp_path / "more"
    shutil.copytree(labelled / "scans", extra)
    (tmp_path / "labels.csv").write_text("file,category\nmore/coast.pcd,coast\n")
    rows = _predict(f"input={extra}", f"labels={tmp_path / 'labels.csv'}", f"out={tmp_path / 'o.csv'}")
    assert len(rows) == 6 and [r["label"] for r in rows].count("") == 5
    assert "labelled scans: 1 of 6" in capsys.readouterr().out


@pytest.mark.parametrize("row, match, error", [
    ("scans/coast.pcd,beach", r"labels.csv:3: category 'beach' is not one of coast", ConfigError),
    ("scans/none.pcd,coast", r"labels.csv:3: scans/none.pcd not found", ScanError),
    ("scans/coast.pcd,coast,hdl99", r"labels.csv:3: sensor 'hdl99' is not a preset", ConfigError),
])
def test_a_bad_labels_row_is_refused_naming_its_line(labelled, tmp_path, row, match, error):
    bad = labelled / f"bad-{abs(hash(row))}.csv"
    bad.write_text(f"file,category,sensor\nscans/forest.pcd,forest,\n{row}\n")
    with pytest.raises(error, match=match.replace("labels.csv", bad.name)):
        _predict(f"labels={bad}", f"out={tmp_path / 'o.csv'}")
    assert not (tmp_path / "o.csv").exists()


def test_each_scan_is_read_with_the_sensor_its_row_names(tmp_path):
    """An HDL-64E scan read as one: 64 rings over +2 .. -24.3 deg, not the HDL-32E's 32
    over +10.7 .. -30.7 deg (the checkpoint's own sensor)."""
    from mpo_lightning.data.inputs import read_input
    from mpo_lightning.data.sensors import make_sensor
    from mpo_lightning.models.inference import load_model

    kitti = real_file("kitti_seq00_000000.bin")
    shutil.copy(kitti, tmp_path / "k.bin")
    (tmp_path / "as64.csv").write_text("file,category,sensor\nk.bin,residential,hdl64e\n")
    (tmp_path / "as32.csv").write_text("file,category\nk.bin,residential\n")
    a = _predict(f"labels={tmp_path / 'as64.csv'}", f"out={tmp_path / 'a.csv'}")[0]
    b = _predict(f"labels={tmp_path / 'as32.csv'}", f"out={tmp_path / 'b.csv'}")[0]
    c = _predict(f"labels={tmp_path / 'as32.csv'}", "sensor=hdl64e", f"out={tmp_path / 'c.csv'}")[0]
    probs = [np.array([r[f"p_{k}"] for k in CATEGORIES]) for r in (a, b, c)]
    assert not np.allclose(probs[0], probs[1]) and np.allclose(probs[0], probs[2])
    hp = load_model(CKPT)[1]
    as64 = read_input(kitti, hp, make_sensor("hdl64e"))[0].numpy()
    as32 = read_input(kitti, hp, make_sensor("hdl32e"))[0].numpy()
    # read as an HDL-32E, the rows above the HDL-64E's top beam (+2 deg) are empty
    assert (as32[:6] > 0).mean() < 0.05 and (as64[:6] > 0).mean() > 0.8


# ------------------------------------------------------------------ domain randomisation


def _batch():
    import torch

    g = torch.Generator().manual_seed(0)
    x = torch.rand(8, 2, 32, 384, generator=g) * 0.5 + 0.1  # every pixel a return
    return x


def test_augmentation_is_off_when_off_and_each_option_changes_only_what_it_names():
    import torch

    from mpo_lightning.data.augment import check_augment, domain_randomize

    x = _batch()
    off = check_augment({"depth_scale": None, "bottom_rows": 0, "top_rows": 0, "intensity_gain": None})
    assert off == {} and torch.equal(domain_randomize(x, off, 0, 1), x)
    g = torch.Generator().manual_seed(1)
    # the scene's scale: depth times s, reflectance kept, ranges past the maximum gone
    y = domain_randomize(x, check_augment({"depth_scale": [1.5, 3.0]}), 0, 1, g)
    s = y[:, 0] / x[:, 0]
    kept = y[:, 0] > 0
    per_scan = torch.stack([s[i][kept[i]].mean() for i in range(8)])
    assert (per_scan > 1.49).all() and (per_scan < 3.01).all() and per_scan.std() > 0.05
    assert torch.allclose(s[kept], per_scan.repeat_interleave(kept.sum((1, 2))), rtol=1e-5)
    assert torch.equal(y[:, 1][kept], x[:, 1][kept]) and (y[~kept[:, None].expand_as(y)] == 0).all()
    assert not kept.all() and ((x[:, 0] * per_scan[:, None, None])[~kept] > 1 - 1e-5).all()
    # rows: 0..k at the bottom or top return nothing, the rest untouched
    for key, rows in (("bottom_rows", slice(28, 32)), ("top_rows", slice(0, 4))):
        y = domain_randomize(x, check_augment({key: 4}), 0, 1, g)
        blank = (y == 0).all(1).all(-1)  # (N, H): rows empty in both channels
        keep = torch.ones(32, dtype=torch.bool)
        keep[rows] = False
        assert not blank[:, keep].any() and torch.equal(y[:, :, keep], x[:, :, keep])
        n_blank = blank.sum(1)
        assert n_blank.max() <= 4 and len(set(n_blank.tolist())) > 1
    # intensity gain: the reflectance channel only, clipped at 1
    y = domain_randomize(x, check_augment({"intensity_gain": [2.0, 4.0]}), 0, 1, g)
    assert torch.equal(y[:, 0], x[:, 0]) and (y[:, 1] >= x[:, 1]).all() and y[:, 1].max() <= 1
    # range cut: returns beyond c (per scan, of the maximum range) lost in both channels
    y = domain_randomize(x, check_augment({"range_cut": [0.2, 0.5]}), 0, 1, g)
    lost = (y == 0).all(1)
    assert torch.equal(y[~lost[:, None].expand_as(y)], x[~lost[:, None].expand_as(x)])
    far = torch.stack([x[i, 0][lost[i]].min() for i in range(8)])  # each scan's cut
    near = torch.stack([x[i, 0][~lost[i]].max() for i in range(8)])
    assert (near < far).all() and (far > 0.2 - 1e-3).all() and (near < 0.5 + 1e-3).all()
    assert far.std() > 0.02  # one cut per scan
    # ray drop: returns lost at scattered pixels, in both channels together, each scan its own
    # share below r; the returns kept untouched
    y = domain_randomize(x, check_augment({"ray_drop": 0.3}), 0, 1, g)
    lost = (y == 0).all(1)
    assert torch.equal((y == 0).any(1), lost) and torch.equal(y[~lost[:, None].expand_as(y)],
                                                             x[~lost[:, None].expand_as(x)])
    share = lost.float().mean((1, 2))
    assert (share < 0.3 + 0.01).all() and share.std() > 0.03 and share.max() > 0.1
    rows, cols = lost.float().mean(2), lost.float().mean(1)  # scattered, not whole rows or columns
    assert (rows < 0.5).all() and (cols < 0.7).all()
    # a depth-only batch has no reflectance channel to scale
    d = x[:, :1]
    assert torch.equal(domain_randomize(d, check_augment({"intensity_gain": [2.0, 4.0]}), 0, None), d)


@pytest.mark.parametrize("spec, match", [
    ({"depth_scale": [2.0, 1.0]}, "data.augment.depth_scale"),
    ({"bottom_rows": -1}, "data.augment.bottom_rows"),
    ({"flip_rows": 2}, "data.augment.flip_rows: no such option"),
    ({"range_cut": [0.5, 1.5]}, "data.augment.range_cut=.*<= 1 \\(of the sensor's maximum range\\)"),
    ({"ray_drop": 1.0}, "data.augment.ray_drop=1.0: .*in \\(0, 1\\)"),
    ({"ray_drop": [0, 0.2]}, "data.augment.ray_drop="),
])
def test_a_bad_augmentation_is_refused_naming_its_key(spec, match):
    from mpo_lightning.data.augment import check_augment

    with pytest.raises(ConfigError, match=match):
        check_augment(spec)


def test_simulator_randomisation_is_off_when_off_and_changes_what_it_names():
    from mpo_lightning.data.projection import HDL32E, to_panorama
    from mpo_lightning.data.synthetic.build import synthetic_fingerprint
    from mpo_lightning.data.synthetic.simulator import check_randomize, scan_setting, simulate_scan

    off = check_randomize({"mount_height": None, "roof_rings": None, "sensors": None})
    assert off == {} and scan_setting(off, "urban", 0, 3, 0, HDL32E) == (HDL32E, 1.9, 1, {})
    assert synthetic_fingerprint("tiny", 0, HDL32E, off) == synthetic_fingerprint("tiny", 0, HDL32E)
    on = check_randomize({"roof_rings": [0, 0]})
    assert synthetic_fingerprint("tiny", 0, HDL32E, on) != synthetic_fingerprint("tiny", 0, HDL32E)
    default = to_panorama(simulate_scan("coast", 0, 0), HDL32E)[0]
    assert (default[31] == 0).all()  # the roof hides the lowest ring
    no_roof = to_panorama(simulate_scan("coast", 0, 0, roof_rings=0), HDL32E)[0]
    three = to_panorama(simulate_scan("coast", 0, 0, roof_rings=3), HDL32E)[0]
    assert (no_roof[31] > 0).mean() > 0.9 and (three[29:] == 0).all() and (three[28] > 0).mean() > 0.9
    assert np.array_equal(no_roof[:31], default[:31])  # the roof changes nothing else
    # the mount height: the flat ground of the lower rows is as much nearer as the sensor lower
    low = to_panorama(simulate_scan("coast", 0, 0, height=0.95), HDL32E)[0]
    ratio = np.median(low[24:31][low[24:31] > 0]) / np.median(default[24:31][default[24:31] > 0])
    assert ratio == pytest.approx(0.5, abs=0.05)
    # a scan's own sensor: an HDL-64E's 64 rings over +2 .. -24.3 deg, projected on that view
    spec = check_randomize({"sensors": ["hdl64e"], "mount_height": [1.0, 2.0], "roof_rings": [0, 2]})
    sensor, height, rings, intensity = scan_setting(spec, "urban", 0, 3, 0, HDL32E)
    assert (sensor.name, sensor.n_rings, sensor.height, sensor.width) == ("hdl64e", 64, 32, 384)
    assert 1.0 <= height <= 2.0 and rings in (0, 1, 2) and intensity == {}
    assert scan_setting(spec, "urban", 0, 3, 0, HDL32E) == (sensor, height, rings, {})  # a scan's own
    points = simulate_scan("urban", 0, 3, sensor=sensor, height=height, roof_rings=rings)
    elevation = np.degrees(np.arcsin(points[:, 2] / np.linalg.norm(points[:, :3], axis=1)))
    assert elevation.max() < 2.6 and elevation.min() > -25.0
    with pytest.raises(ConfigError, match="data.randomize.sensors: hdl99 is not a preset"):
        check_randomize({"sensors": ["hdl99"]})
    with pytest.raises(ConfigError, match="data.randomize.mount_height"):
        check_randomize({"mount_height": [3.0, 1.0]})


def test_open_streets_set_a_share_of_urban_areas_back_behind_trees_and_leave_the_rest_alone():
    from mpo_lightning import CATEGORIES
    from mpo_lightning.data.projection import HDL32E
    from mpo_lightning.data.synthetic.build import synthetic_fingerprint
    from mpo_lightning.data.synthetic.scenes import M, urban
    from mpo_lightning.data.synthetic.simulator import check_randomize, is_open_street, simulate_scan

    assert check_randomize({"open_streets": 0.5}) == {"open_streets": 0.5}
    assert (synthetic_fingerprint("tiny", 0, HDL32E, {"open_streets": 0.5})
            != synthetic_fingerprint("tiny", 0, HDL32E))
    opened = [s for s in range(40) if is_open_street("urban", s, 0, 0.5)]
    assert 10 <= len(opened) <= 30  # a share of the areas, drawn per area
    assert set(opened) <= {s for s in range(40) if is_open_street("urban", s, 0, 0.8)}
    assert not any(is_open_street(c, s, 0, 1.0) for c in CATEGORIES if c != "urban" for s in range(5))
    shut = next(s for s in range(40) if s not in opened)  # an area it does not take: as before
    np.testing.assert_array_equal(simulate_scan("urban", shut, 2, open_streets=0.5),
                                  simulate_scan("urban", shut, 2))
    np.testing.assert_array_equal(simulate_scan("forest", 0, 2, open_streets=1.0),
                                  simulate_scan("forest", 0, 2))

    def area(s, open_street):
        rng = np.random.default_rng([0, CATEGORIES.index("urban"), s, 1])
        v, t, m = urban(rng, open_street).parts.merged()
        tall = np.isin(m, [M["concrete"], M["glass"]]) & (v[t][:, :, 2].max(1) > 3.5)  # facades
        return np.abs(v[t[tall]][:, :, 1]).min(), (m == M["bark"]).any()

    for s in opened[:3]:  # the same street and walk; the building line 10-40 m further back
        (line, _), (open_line, trees) = area(s, False), area(s, True)
        assert line + 9.5 < open_line < line + 42.5 and trees
    assert not np.array_equal(simulate_scan("urban", opened[0], 2, open_streets=0.5),
                              simulate_scan("urban", opened[0], 2))
    with pytest.raises(ConfigError, match="data.randomize.open_streets"):
        check_randomize({"open_streets": 1.5})


def test_intensity_randomisation_changes_only_the_intensities_it_names():
    """``falloff``: the power of the range fall-off (0: level with range, as real scans are);
    ``laser_gain``: each ring's own gain; ``speckle``: the per-return noise's sigma;
    ``albedo``: one factor per object. Each changes what the sensor reports and nothing else:
    the same returns at the same ranges (the weak returns lost are the default's)."""
    from mpo_lightning.data.projection import HDL32E
    from mpo_lightning.data.synthetic.simulator import check_randomize, scan_setting, simulate_scan

    def by_range(points):
        r = np.linalg.norm(points[:, :3], axis=1)
        return [float(np.median(points[(r >= a) & (r < b), 3])) for a, b in ((5, 8), (20, 40))]

    spec = check_randomize({"falloff": [0.0, 0.0], "laser_gain": 0.3, "speckle": [0.1, 0.2], "albedo": 0.5})
    _, _, _, model = scan_setting(spec, "residential", 0, 2, 0, HDL32E)
    assert model["power"] == 0.0 and model["laser_gains"].shape == (32,)
    assert 0.1 <= model["speckle"] <= 0.2 and model["albedo"] == 0.5
    default, rays = simulate_scan("residential", 0, 2, with_rays=True)

    def randomised(**intensity):
        points, its_rays = simulate_scan("residential", 0, 2, with_rays=True, intensity=intensity)
        np.testing.assert_array_equal(its_rays, rays)  # the same returns ...
        np.testing.assert_array_equal(points[:, :3], default[:, :3])  # ... at the same ranges
        return points[:, 3]

    near, far = by_range(default)
    level = default.copy()
    level[:, 3] = randomised(power=0.0)
    near0, far0 = by_range(level)
    # past 5 m the default falls as (5 / r) ** 1.5: ~0.1 of it at 20-40 m; level, it stays
    assert far / near < 0.3 and far0 / near0 > 0.6
    # per-laser gains: one ring x 3, the others x 1 -> that ring's intensities x ~3, others equal
    gains = np.ones(32)
    gains[20] = 3.0
    a, b = default[:, 3], randomised(laser_gains=gains)
    ring = rays // HDL32E.n_columns
    np.testing.assert_array_equal(a[ring != 20], b[ring != 20])
    assert np.median(b[(ring == 20) & (a > 5)] / a[(ring == 20) & (a > 5)]) == pytest.approx(3.0, rel=0.05)
    # no speckle: the mean alone, and the default's speckle from the same draw on top of it,
    # log(a / b) = 0.4 z - 0.08 (a z per return: chosen on b, the returns are not chosen on z)
    b = randomised(speckle=0.0)
    bright = (b > 40) & (b < 120)
    assert 0.34 < np.std(np.log(np.maximum(a[bright], 1) / b[bright])) < 0.44
    # albedo: a factor per object, so neighbouring returns of one surface share it
    bright = a > 40
    b = randomised(albedo=0.5)
    ratio = np.log(np.maximum(b, 1) / np.maximum(a, 1))
    pair = bright[:-1] & bright[1:] & (np.diff(rays) == 1)  # the next firing of the same ring
    assert np.std(ratio[:-1][pair]) > 0.2 and np.mean(np.abs(np.diff(ratio)[pair]) < 0.05) > 0.8
    for bad, key in (({"falloff": [2, 1]}, "falloff"), ({"laser_gain": 0}, "laser_gain"),
                     ({"speckle": [0.5, 0.1]}, "speckle"), ({"albedo": 2}, "albedo")):
        with pytest.raises(ConfigError, match=f"data.randomize.{key}"):
            check_randomize(bad)


# ------------------------------------------------------------------ adaptation without labels


def test_adapt_bn_changes_batch_norm_statistics_and_nothing_else():
    import torch

    from mpo_lightning.models import create
    from mpo_lightning.models.adapt import adapt_batchnorm

    torch.manual_seed(0)
    net = create("vgg", width=0.125).eval()
    scans = torch.rand(10, 1, 32, 384) * 0.3
    adapted = adapt_batchnorm(net, scans)
    before, after = net.state_dict(), adapted.state_dict()
    changed = {k for k in before if not torch.equal(before[k], after[k])}
    bn2d = {n for n, m in net.named_modules() if isinstance(m, torch.nn.BatchNorm2d)}
    assert changed == {f"{n}.{s}" for n in bn2d for s in ("running_mean", "running_var")}
    # the first layer's statistics are its inputs' (conv1's outputs over every pixel of every scan)
    with torch.no_grad():
        c1 = net.features.conv1[0](scans)
    bn1 = adapted.features.conv1[1]
    torch.testing.assert_close(bn1.running_mean, c1.mean((0, 2, 3)), rtol=1e-4, atol=1e-6)
    torch.testing.assert_close(bn1.running_var, c1.var((0, 2, 3)), rtol=1e-3, atol=1e-7)
    # layer by layer: conv2's statistics are of what the adapted conv1 block gives
    with torch.no_grad():
        c2 = adapted.features.conv2[0](adapted.features.pool1(adapted.features.conv1(scans)))
    torch.testing.assert_close(adapted.features.conv2[1].running_mean, c2.mean((0, 2, 3)),
                               rtol=1e-4, atol=1e-6)
    assert not adapted.training and net.training is False  # the original is untouched
    all_layers = adapt_batchnorm(net, scans, "all").state_dict()
    assert not torch.equal(all_layers["fc1.1.running_mean"], before["fc1.1.running_mean"])
    # the first k: the shallow layers only, the rest as trained
    first2 = adapt_batchnorm(net, scans, 2).state_dict()
    changed = {k.rsplit(".", 1)[0] for k in before if not torch.equal(before[k], first2[k])}
    assert changed == {"features.conv1.1", "features.conv2.1"}
    torch.testing.assert_close(first2["features.conv2.1.running_mean"],
                               after["features.conv2.1.running_mean"])


def test_predict_adapt_bn_reads_no_label(labelled, tmp_path, capsys):
    """The same predictions whatever the labels CSV says: adaptation sees the scans only."""
    (tmp_path / "wrong.csv").write_text("file,category\n" + "".join(
        f"{labelled}/scans/{c}.pcd,{CATEGORIES[(i + 1) % 6]}\n" for i, c in enumerate(CATEGORIES)))
    rows = {}
    for name, labels in (("right", labelled / "labels.csv"), ("wrong", tmp_path / "wrong.csv")):
        rows[name] = _predict(f"labels={labels}", "adapt=bn", f"adapt_on={labelled / 'scans'}",
                              f"out={tmp_path / name}.csv")
    strip = [[r[k] for k in r if k.startswith("p_")] for r in rows["right"]]
    assert strip == [[r[k] for k in r if k.startswith("p_")] for r in rows["wrong"]]
    plain = _predict(f"labels={labelled / 'labels.csv'}", f"out={tmp_path / 'plain.csv'}")
    assert strip != [[r[k] for k in r if k.startswith("p_")] for r in plain]  # it did adapt
    out = capsys.readouterr().out
    assert "re-estimated on 6 unlabelled scans of" in out
    _predict(f"labels={labelled / 'labels.csv'}", "adapt=bn", f"out={tmp_path / 't.csv'}")
    assert "transductive" in capsys.readouterr().out


# one randomised tiny cache for the module's runs (open streets as the sim2real profile has them)
RANDOMISED = ("data.randomize.roof_rings=[0,2]", "data.randomize.open_streets=0.5")


@pytest.fixture(scope="module")
def randomised_cache(tmp_path_factory):
    return tmp_path_factory.mktemp("randomised-cache")


@pytest.mark.e2e
def test_a_randomised_run_trains_tests_and_its_checkpoint_loads(randomised_cache, tmp_path):
    """Through the entry point: the randomised simulator's own cache, the augmented batches
    (sector_mix's soft targets in the loss and the accuracy), and a checkpoint whose data
    hyper-parameters hold lists (loaded by the safe unpickler)."""
    import json

    from mpo_lightning.models.checkpoints import read_checkpoint
    from mpo_lightning.train import train
    from tests.helpers import NO_TEST_FIGURES, tiny_config

    train(tiny_config("data.augment.depth_scale=[0.8,1.25]", "data.augment.bottom_rows=2",
                      "data.augment.sector_mix=0.5", "data.augment.ray_drop=0.1", *RANDOMISED,
                      *NO_TEST_FIGURES,
                      cache_dir=randomised_cache, output_root=tmp_path))
    run = tmp_path / "default" / "vgg" / "depth" / "fold=0"
    m = json.loads((run / "metrics.json").read_text())
    assert m["n_test"] == 24 and m["config"]["data"]["randomize"]["roof_rings"] == [0, 2]
    caches = sorted(p.name for p in randomised_cache.iterdir() if p.is_dir())
    assert len(caches) == 1 and caches[0].startswith("synthetic-tiny-seed0-r")  # not the default one
    hp = read_checkpoint(run / "checkpoints" / "best.ckpt")["datamodule_hyper_parameters"]
    assert list(hp["augment"]["depth_scale"]) == [0.8, 1.25] and hp["augment"]["sector_mix"] == 0.5
    assert hp["augment"]["ray_drop"] == 0.1


@pytest.mark.e2e
def test_sim2real_trains_from_nothing_scores_the_labelled_scans_and_writes_its_files(
        randomised_cache, labelled, tmp_path, capsys):
    from mpo_lightning import sim2real
    from tests.helpers import NO_TEST_FIGURES

    out = tmp_path / "out"
    labels = tmp_path / "labels.csv"  # the first scan's row names its sensor
    lines = (labelled / "labels.csv").read_text().splitlines()
    labels.write_text("file,category,sensor\n" + "".join(
        f"{labelled / f},{c},{'hdl32e' if i == 0 else ''}\n"
        for i, (f, c) in enumerate(line.split(",") for line in lines[1:])))
    args = [f"outputs={out}", f"eval={labels}", "--", "data.preset=tiny",
            "model_width=0.125", "trainer.max_epochs=1", f"paths.cache_dir={randomised_cache}",
            "data.randomize.sensors=null", "data.randomize.mount_height=null",
            # one area a set, so that the run reuses the module's cache (built without it)
            "data.randomize.areas_per_set=null", *RANDOMISED, *NO_TEST_FIGURES]
    assert sim2real.main(args) == 0
    folder = out / "sim2real"
    assert (folder / "model.ckpt").stat().st_size > 10000
    rows = list(csv.DictReader((folder / "eval.csv").open()))
    assert len(rows) == 6 and all(r["correct"] == str(int(r["category"] == r["label"])) for r in rows)
    table = (folder / "table.md").read_text()
    assert table in capsys.readouterr().out and table.count("| `") == 6 and "mean p(true)" in table
    # the held-out world beside the real scans: every one of its scans, at the run's tiny preset
    heldout = json.loads((folder / "heldout.json").read_text())
    assert heldout["n"] == 240 == sum(map(sum, heldout["confusion"])) and heldout["preset"] == "tiny"
    assert f"Held-out world (240 scans, never trained on): {heldout['accuracy']:.2f} %" in table
    # each labelled scan's Grad-CAM and its data, which draw the same picture with no checkpoint
    from mpo_lightning.explain import explain

    assert table.count("](explain/") == 6
    for i, r in enumerate(rows):
        png = folder / "explain" / f"{Path(r['file']).name}.png"
        data = json.loads(png.with_suffix(".json").read_text())
        assert data["predicted"] == r["category"] and data["target"] == r["category"]
        assert data["ckpt"] == "../model.ckpt" and data["input"] == r["file"]
        assert [float(r[f"p_{c}"]) for c in CATEGORIES] == pytest.approx(data["probabilities"], abs=1e-4)
        # the row's sensor where it names one, the checkpoint's elsewhere
        assert (data["projection"].get("input_sensor") == "hdl32e") == (i == 0)
        again = tmp_path / "again.png"
        explain([f"data={png.with_suffix('.json')}", f"out={again}"])
        assert again.read_bytes() == png.read_bytes()
    # a bad labels CSV is refused before any training
    (tmp_path / "bad.csv").write_text("file,category\nnone.pcd,coast\n")
    with pytest.raises(ScanError, match="bad.csv:2: none.pcd not found"):
        sim2real.main(["--outputs", str(tmp_path / "o2"), "--eval", str(tmp_path / "bad.csv")])
    assert not (tmp_path / "o2").exists()

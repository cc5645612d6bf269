"""Real-data code path: scan folders in the dataset layout, ingested like the real Sparse MPO."""

import shutil

import numpy as np
import pytest

from mpo_lightning import CATEGORIES
from mpo_lightning.data import DatasetError, ScanError, ingest, list_dataset, load_cache
from mpo_lightning.data.projection import to_panorama
from mpo_lightning.data.synthetic.generate import write_pcd
from mpo_lightning.data.synthetic.simulator import simulate_scan

REAL_NAMES = {"coast": "Coast", "forest": "Forest", "parking_in": "ParkingIn",
              "parking_out": "ParkingOut", "residential": "Residential", "urban": "Urban"}


def make_tree(root, n_sets=2, n_scans=2, names=REAL_NAMES):
    for c in CATEGORIES:
        for s in range(n_sets):
            d = root / names[c] / f"set{s + 1:02d}"
            d.mkdir(parents=True)
            for i in range(n_scans):
                write_pcd(d / f"scan{i:05d}.pcd", simulate_scan(c, s, i))
    return root


@pytest.fixture(scope="module")
def tree(tmp_path_factory):
    return make_tree(tmp_path_factory.mktemp("mpo"))


def test_ingest_equals_direct_projection(tree, tmp_path):
    cache = load_cache(ingest(tree, tmp_path / "c", workers=1))
    assert cache.panoramas.shape == (6 * 2 * 2, 2, 32, 384)
    assert cache.panoramas.dtype == np.float16
    i = cache.source.index(str(tree / "Urban" / "set02" / "scan00001.pcd"))
    assert (CATEGORIES[cache.category[i]], cache.set[i], cache.scan[i]) == ("urban", 1, 1)
    direct = to_panorama(simulate_scan("urban", 1, 1))
    np.testing.assert_allclose(cache.panoramas[i].astype(np.float32), direct, atol=2e-3)


def test_cache_is_reused_and_rebuilt_when_listing_changes(tree, tmp_path):
    path = ingest(tree, tmp_path / "c", workers=1)
    stamp = (path / "panoramas.npy").stat().st_mtime_ns
    assert ingest(tree, tmp_path / "c", workers=1) == path
    assert (path / "panoramas.npy").stat().st_mtime_ns == stamp
    extra = tree / "Coast" / "set01" / "scan00099.pcd"
    write_pcd(extra, simulate_scan("coast", 0, 99))
    try:
        assert len(load_cache(ingest(tree, tmp_path / "c", workers=1)).source) == 25
    finally:
        extra.unlink()


def test_flat_layout(tmp_path):
    for c in range(6):
        for s in (1, 2):
            pts = simulate_scan(CATEGORIES[c], s - 1, 0)[:2048]
            organised = np.zeros((32, 64, 4), np.float32)
            organised.reshape(-1, 4)[: len(pts)] = pts
            np.save(tmp_path / f"class{c}_set{s:03d}_scan{0:05d}.npy", organised)
    entries = list_dataset(tmp_path)
    assert len(entries) == 12 and {e[1] for e in entries} == {0, 1}
    cache = load_cache(ingest(tmp_path, tmp_path / "cache", workers=1))
    assert cache.panoramas.shape[0] == 12 and cache.panoramas.any()


def test_missing_category_names_it(tree, tmp_path):
    root = tmp_path / "root"
    shutil.copytree(tree, root)
    shutil.rmtree(root / "Forest")
    with pytest.raises(DatasetError, match="'forest' is missing"):
        list_dataset(root)


def test_empty_set_names_the_folder(tree, tmp_path):
    root = tmp_path / "root"
    shutil.copytree(tree, root)
    for f in (root / "Urban" / "set02").iterdir():
        f.unlink()
    with pytest.raises(DatasetError, match=r"Urban/set02: empty set"):
        list_dataset(root)


def test_truncated_scan_stops_ingest_and_writes_no_cache(tree, tmp_path):
    root = tmp_path / "root"
    shutil.copytree(tree, root)
    bad = root / "Coast" / "set01" / "scan00000.pcd"
    bad.write_bytes(bad.read_bytes()[:5000])
    with pytest.raises(ScanError, match="scan00000.pcd"):
        ingest(root, tmp_path / "cache", workers=1)
    assert not (tmp_path / "cache").exists()
    cache = load_cache(ingest(root, tmp_path / "cache", workers=1, on_bad_scan="skip"))
    assert len(cache.source) == 23 and str(bad) not in cache.source


def test_scans_without_intensity_fail_only_for_reflectance(tmp_path):
    from mpo_lightning.data.datamodule import MPODataModule

    root = tmp_path / "root"
    for c in CATEGORIES:
        for s in range(3):
            (root / c / f"set{s}").mkdir(parents=True)
            np.save(root / c / f"set{s}" / "scan0.npy", simulate_scan(c, s, 0)[:, :3])  # xyz only
    kw = dict(source="scans", root=str(root), cache_dir=str(tmp_path / "cache"), workers=1)
    dm = MPODataModule(modality="depth", **kw)
    dm.prepare_data()
    dm.setup()
    dm = MPODataModule(modality="reflectance", **kw)
    dm.prepare_data()
    with pytest.raises(ScanError, match=r"scan0.npy: no intensity field.*data.modality=reflectance"):
        dm.setup()


def test_duplicate_scan_ids_and_custom_category_names(tmp_path):
    names = {**REAL_NAMES, "coast": "Kaigan"}
    root = make_tree(tmp_path / "root", n_sets=1, n_scans=1, names=names)
    with pytest.raises(DatasetError, match="'coast' is missing.*data.category_dirs"):
        list_dataset(root)
    assert len(list_dataset(root, {"coast": ["Kaigan"]})) == 6
    simulate_scan("urban", 0, 0).tofile(root / "Urban" / "set01" / "scan00000.bin")
    with pytest.raises(DatasetError, match="duplicate scan id 'scan00000'"):
        list_dataset(root, {"coast": ["Kaigan"]})

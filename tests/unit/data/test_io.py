import numpy as np
import pytest

from mpo_lightning.data import ScanError, load_scan, read_panorama, read_scan
from mpo_lightning.data.synthetic.generate import write_pcd


def cloud(n=500, seed=0):
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.normal(0, 10, (n, 3)), rng.uniform(0, 255, n)]).astype(np.float32)


def test_pcd_keeps_intensity(tmp_path):
    pts = cloud()
    write_pcd(tmp_path / "a.pcd", pts)
    back = read_scan(tmp_path / "a.pcd")
    assert back.dtype == np.float32 and back.shape == (500, 4)
    np.testing.assert_allclose(back, pts, rtol=1e-6)


def test_ply_through_tensor_api(tmp_path):
    import open3d as o3d
    import open3d.core as o3c

    pts = cloud()
    pcd = o3d.t.geometry.PointCloud(o3c.Tensor(pts[:, :3]))
    pcd.point.intensity = o3c.Tensor(pts[:, 3:4])
    o3d.t.io.write_point_cloud(str(tmp_path / "a.ply"), pcd)
    np.testing.assert_allclose(read_scan(tmp_path / "a.ply"), pts, rtol=1e-6)


def test_bin_and_npy(tmp_path):
    pts = cloud()
    pts.tofile(tmp_path / "a.bin")
    np.testing.assert_array_equal(read_scan(tmp_path / "a.bin"), pts)
    np.save(tmp_path / "a.npy", pts)
    np.testing.assert_array_equal(read_scan(tmp_path / "a.npy"), pts)


def test_nan_points_dropped_and_counted(tmp_path):
    pts = cloud(10)
    pts[[2, 5], 0] = np.nan
    pts.tofile(tmp_path / "a.bin")
    scan = load_scan(tmp_path / "a.bin")
    assert scan.n_dropped == 2 and len(scan.points) == 8


def test_truncated_pcd_names_the_file(tmp_path):
    write_pcd(tmp_path / "a.pcd", cloud(2000))
    data = (tmp_path / "a.pcd").read_bytes()
    (tmp_path / "cut.pcd").write_bytes(data[: len(data) // 2])
    with pytest.raises(ScanError, match="cut.pcd"):
        read_scan(tmp_path / "cut.pcd")


@pytest.mark.parametrize("name,content", [("bad.bin", b"x" * 17), ("empty.pcd", b""),
                                          ("junk.ply", b"not a ply"), ("a.xyz", b"1 2 3")])
def test_bad_files_raise_scan_error(tmp_path, name, content):
    (tmp_path / name).write_bytes(content)
    with pytest.raises(ScanError, match=name):
        read_scan(tmp_path / name)


def test_missing_intensity_when_required(tmp_path):
    np.save(tmp_path / "xyz.npy", cloud()[:, :3])
    assert read_scan(tmp_path / "xyz.npy")[:, 3].max() == 0
    with pytest.raises(ScanError, match="intensity"):
        read_scan(tmp_path / "xyz.npy", require_intensity=True)


def test_real_panorama_loads(real_panorama):
    pano = read_panorama(real_panorama)
    assert pano.shape == (1, 32, 384) and pano.dtype == np.float32
    assert 0 <= pano.min() and pano.max() <= 1
    raw = np.load(real_panorama)[..., 0]
    np.testing.assert_allclose(pano[0], raw, atol=1e-6)


def test_panorama_layouts_and_range_check(tmp_path):
    chw = np.random.default_rng(0).random((2, 32, 384)).astype(np.float32)
    np.save(tmp_path / "chw.npy", chw)
    np.savez(tmp_path / "hwc.npz", panorama=np.moveaxis(chw, 0, 2))
    np.testing.assert_array_equal(read_panorama(tmp_path / "chw.npy"), chw)
    np.testing.assert_array_equal(read_panorama(tmp_path / "hwc.npz"), chw)
    np.save(tmp_path / "raw.npy", chw * 100)
    with pytest.raises(ScanError, match=r"raw.npy.*\[0, 1\]"):
        read_panorama(tmp_path / "raw.npy")


def _pcd(path, header_fields, table: np.ndarray, data="binary"):
    names = " ".join(header_fields[0])
    head = (f"VERSION 0.7\nFIELDS {names}\nSIZE {' '.join(header_fields[1])}\n"
            f"TYPE {' '.join(header_fields[2])}\nCOUNT {' '.join(['1'] * len(header_fields[0]))}\n"
            f"WIDTH {len(table)}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {len(table)}\nDATA {data}\n")
    if data == "binary":
        path.write_bytes(head.encode() + table.tobytes())
    else:
        path.write_text(head + "\n".join(" ".join(str(v) for v in row) for row in table.tolist()) + "\n")
    return path


def test_binary_pcd_read_with_numpy_gives_what_open3d_reads(tmp_path, monkeypatch):
    from pathlib import Path

    from mpo_lightning.data import io
    from tests.conftest import real_file

    rng = np.random.default_rng(0)
    table = np.zeros(500, [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("intensity", "u1"),
                           ("ring", "<u2"), ("_", "u1")])
    for k in ("x", "y", "z"):
        table[k] = rng.normal(0, 10, 500)
    table["intensity"], table["ring"] = rng.integers(0, 255, 500), rng.integers(0, 32, 500)
    fields = (["x", "y", "z", "intensity", "ring", "_"], ["4", "4", "4", "1", "2", "1"],
              ["F", "F", "F", "U", "U", "U"])
    ours = _pcd(tmp_path / "ring.pcd", fields, table)
    simulated = tmp_path / "sim.pcd"
    write_pcd(simulated, np.column_stack([table["x"], table["y"], table["z"],
                                          table["intensity"].astype(np.float32)]))
    for path in (ours, simulated, real_file("hdl32e_indoor.pcd")):
        fast = io._read_pcd_binary(Path(path))
        with monkeypatch.context() as m:
            m.setattr(io, "_read_pcd_binary", lambda p: None)  # Open3D's own reader
            slow = io._read_open3d(Path(path))
        np.testing.assert_array_equal(fast.points, slow.points)
        assert fast.ring == slow.ring and fast.has_intensity == slow.has_intensity
        assert (fast.ring_ids is None) == (slow.ring_ids is None)
    assert np.array_equal(io._read_pcd_binary(ours).ring_ids, table["ring"])
    # ASCII goes to Open3D; a binary one cut short is one line
    assert io._read_pcd_binary(_pcd(tmp_path / "a.pcd", fields, table, data="ascii")) is None
    cut = tmp_path / "cut.pcd"
    cut.write_bytes(ours.read_bytes()[:-100])
    with pytest.raises(ScanError, match=r"cut.pcd: truncated: header says 500 points, read 493"):
        read_scan(cut)

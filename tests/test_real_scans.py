"""Real scans from public repositories (``../shared/real/``, see its README), read through the
public readers: each test asserts a property that reading them as another format breaks."""

import numpy as np
import pytest

from mpo_lightning.data import load_scan, read_scan, to_panorama
from tests.conftest import SHARED

REAL = SHARED / "real"


@pytest.fixture
def real(request):
    def find(name):
        path = REAL / name
        if not path.is_file():
            if __import__("os").environ.get("CI"):
                pytest.fail(f"{path} is missing (set MPO_SHARED_DIR)")
            pytest.skip(f"{path} not found beside this checkout")
        return path
    return find


def test_nuscenes_pcd_bin_is_five_floats_with_its_ring_as_row(real):
    scan = load_scan(real("nuscenes_n015_lidar_top.pcd.bin"))
    assert len(scan.points) == 34_688  # = 1,084 firings x 32, before any range filter
    assert scan.rows is not None and scan.rows.min() == 0 and scan.rows.max() == 31
    assert np.bincount(scan.rows).tolist() == [1084] * 32
    assert 0 <= scan.points[:, 3].min() and scan.points[:, 3].max() <= 255
    # ring 0 is the lowest laser: row 31, the lowest elevation
    far = np.linalg.norm(scan.points[:, :3], axis=1) > 3
    elev = np.degrees(np.arcsin(scan.points[far, 2] / np.linalg.norm(scan.points[far, :3], axis=1)))
    top, bottom = np.median(elev[scan.rows[far] == 0]), np.median(elev[scan.rows[far] == 31])
    assert top > 5 and bottom < -25
    # rows from the ring fill more of the panorama than binning by each point's elevation
    by_ring = (to_panorama(scan.points, rows=scan.rows)[0] > 0).mean()
    by_elevation = (to_panorama(scan.points)[0] > 0).mean()
    assert by_ring > by_elevation + 0.01
    assert "nuScenes" in scan.format and scan.firings == 1084


def test_a_20_hz_scan_is_projected_on_its_own_azimuth_grid(real):
    """nuScenes spins at 20 Hz: 1,084 firings a turn. On the HDL-32E's 10 Hz grid of 2,166
    columns every other column is empty and the resize halves the depths (median 0.040)."""
    from mpo_lightning.data.inputs import read_as_panorama
    from mpo_lightning.data.projection import HDL32E

    pano, has_reflectance, _ = read_as_panorama(real("nuscenes_n015_lidar_top.pcd.bin"), HDL32E)
    depth = pano[0][pano[0] > 0]
    assert pano.shape == (2, 32, 384) and has_reflectance
    assert (pano[0] > 0).mean() > 0.84 and np.median(depth) > 0.07


def test_a_pcd_bin_that_is_not_nuscenes_is_refused(tmp_path):
    from mpo_lightning.data import ScanError

    pts = np.random.default_rng(0).random((10, 5)).astype(np.float32) * 100
    pts.tofile(tmp_path / "b.pcd.bin")
    with pytest.raises(ScanError, match="b.pcd.bin: its 5th column is not a ring id"):
        load_scan(tmp_path / "b.pcd.bin")
    (tmp_path / "c.pcd.bin").write_bytes(b"\0" * 24)
    with pytest.raises(ScanError, match="c.pcd.bin: 24 bytes is not a multiple of 20"):
        load_scan(tmp_path / "c.pcd.bin")


def test_indoor_pcd_drops_its_zero_placeholders(real):
    scan = load_scan(real("hdl32e_indoor.pcd"))
    assert scan.n_no_returns == 5_032 and len(scan.points) == 69_088 - 5_032
    assert np.any(scan.points[:, :3] != 0, axis=1).all() and scan.has_intensity


def test_pcd_field_aliases_for_intensity_and_ring(tmp_path):
    import open3d as o3d
    import open3d.core as o3c

    pts = np.random.default_rng(1).normal(size=(64, 3)).astype(np.float32) * 10
    pcd = o3d.t.geometry.PointCloud(o3c.Tensor(pts))
    pcd.point["reflectivity"] = o3c.Tensor(np.full((64, 1), 42.0, np.float32))
    pcd.point["laser_id"] = o3c.Tensor((np.arange(64) % 32).astype(np.float32)[:, None])
    o3d.t.io.write_point_cloud(str(tmp_path / "a.pcd"), pcd)
    scan = load_scan(tmp_path / "a.pcd")
    assert scan.has_intensity and (scan.points[:, 3] == 42).all()
    np.testing.assert_array_equal(scan.rows, 31 - np.arange(64) % 32)
    assert "reflectivity" in scan.format and "laser_id" in scan.format
    np.testing.assert_allclose(read_scan(tmp_path / "a.pcd")[:, :3], pts)


def test_kitti_reflectance_in_0_1_reaches_the_reflectance_channel(real):
    scan = load_scan(real("kitti_seq00_000000.bin"))
    assert len(scan.points) == 124_668 and "[0, 1], scaled to 0-255" in scan.format
    pano = to_panorama(scan.points)
    assert np.median(pano[1][pano[0] > 0]) > 0.1  # read as 0-255 it was ~0.001


def test_a_bin_on_the_velodyne_scale_is_kept(tmp_path):
    pts = np.random.default_rng(2).uniform(0, 50, (100, 4)).astype(np.float32)
    pts.tofile(tmp_path / "v.bin")
    scan = load_scan(tmp_path / "v.bin")
    np.testing.assert_array_equal(scan.points, pts)
    assert "0-255" in scan.format and "scaled" not in scan.format

"""Real scans from public repositories (``../shared/real/``, see its README), read through the
public readers: each test asserts a property that reading them as another format breaks."""

import numpy as np
import pytest

from mpo_lightning.data import load_scan, read_scan, to_panorama
from tests.conftest import real_file


@pytest.fixture
def real():
    return real_file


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

    pano, has_reflectance, _, note = read_as_panorama(real("nuscenes_n015_lidar_top.pcd.bin"), HDL32E)
    assert "rows from ring" in note and "columns from firing" in note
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


def _ring_cloud(n_rings=32, per_ring=8, lowest_first=True):
    """Points on the HDL-32E's beams, ring id 0 on the lowest beam (Velodyne) or the top one."""
    from mpo_lightning.data.projection import HDL32E

    el = np.radians(np.repeat(HDL32E.elevations, per_ring))  # top beam first
    az = np.radians(np.tile(np.linspace(0, 350, per_ring), n_rings))
    xyz = 10 * np.stack([np.cos(el) * np.sin(az), np.cos(el) * np.cos(az), np.sin(el)], 1)
    top_first = np.repeat(np.arange(n_rings), per_ring)
    ring = (n_rings - 1) - top_first if lowest_first else top_first
    return xyz.astype(np.float32), ring, top_first


@pytest.mark.parametrize("lowest_first", [True, False])
def test_pcd_field_aliases_for_intensity_and_ring_in_either_order(tmp_path, lowest_first):
    """``reflectivity`` and ``laser_id`` are found; the ring order (Velodyne: 0 = lowest beam,
    Ouster: 0 = top) is read from the data, so the rows are the beams' whatever the driver."""
    import open3d as o3d
    import open3d.core as o3c

    pts, ring, top_first = _ring_cloud(lowest_first=lowest_first)
    pcd = o3d.t.geometry.PointCloud(o3c.Tensor(pts))
    pcd.point["reflectivity"] = o3c.Tensor(np.full((len(pts), 1), 42.0, np.float32))
    pcd.point["laser_id"] = o3c.Tensor(ring.astype(np.float32)[:, None])
    o3d.t.io.write_point_cloud(str(tmp_path / "a.pcd"), pcd)
    scan = load_scan(tmp_path / "a.pcd")
    assert scan.has_intensity and (scan.points[:, 3] == 42).all()
    np.testing.assert_array_equal(scan.rows, top_first)
    assert "reflectivity" in scan.format and "laser_id" in scan.ring
    assert ("lowest" if lowest_first else "top") in scan.ring
    np.testing.assert_allclose(read_scan(tmp_path / "a.pcd")[:, :3], pts)


def test_ring_ids_beyond_the_sensor_are_refused_naming_the_preset(tmp_path):
    from mpo_lightning.data import ScanError

    pts, ring, _ = _ring_cloud(n_rings=32)
    data = np.column_stack([pts, np.zeros(len(pts)), ring * 2]).astype(np.float32)  # ids 0..62
    import open3d as o3d
    import open3d.core as o3c

    pcd = o3d.t.geometry.PointCloud(o3c.Tensor(pts))
    pcd.point["ring"] = o3c.Tensor(data[:, 4:5])
    o3d.t.io.write_point_cloud(str(tmp_path / "r.pcd"), pcd)
    with pytest.raises(ScanError, match=r"r.pcd: ring ids 0..62 do not fit a 32-ring sensor.*hdl64e"):
        load_scan(tmp_path / "r.pcd")
    rows = load_scan(tmp_path / "r.pcd", n_rings=64).rows  # ids 0..62: rows 63..1
    assert rows.min() == 1 and rows.max() == 63


def test_kitti_reflectance_in_0_1_reaches_the_reflectance_channel(real):
    scan = load_scan(real("kitti_seq00_000000.bin"))
    assert len(scan.points) == 124_668 and "[0, 1] (no value above 1), scaled to 0-255" in scan.intensity_rule
    assert scan.intensity_scale == 1.0 and scan.points[:, 3].max() > 200
    pano = to_panorama(scan.points)
    assert np.median(pano[1][pano[0] > 0]) > 0.1  # read as 0-255 it was ~0.001


def test_a_bin_on_the_velodyne_scale_is_kept(tmp_path):
    pts = np.random.default_rng(2).uniform(0, 50, (100, 4)).astype(np.float32)
    pts.tofile(tmp_path / "v.bin")
    scan = load_scan(tmp_path / "v.bin")
    np.testing.assert_array_equal(scan.points, pts)
    assert "0-255" in scan.intensity_rule and "scaled" not in scan.intensity_rule
    np.testing.assert_array_equal(read_scan(tmp_path / "v.bin", intensity_scale=100)[:, 3],
                                  pts[:, 3] * np.float32(2.55))  # data.intensity_scale wins


def test_intensity_scale_auto_rules():
    from mpo_lightning.data.io import auto_intensity_scale

    assert auto_intensity_scale(np.array([0.2, 0.9]))[0] == 1.0
    assert auto_intensity_scale(np.array([0.0, 1.0, 0.0]))[0] == 255.0  # 0/1 integers: 0-255
    assert auto_intensity_scale(np.array([3.0, 200.0]))[0] == 255.0
    assert auto_intensity_scale(np.array([3.0, 4000.0]))[0] == 65535.0

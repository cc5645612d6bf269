import numpy as np
import pytest

from mpo_lightning.data import HDL32E, Sensor, to_panorama
from tests.helpers import beam_grid_points

# Full resolution (no resize) so that a pixel is one beam x one firing.
FULL = Sensor(height=32, width=2166)


def point(azimuth_deg, elevation_deg, r, intensity=50.0):
    az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
    return [r * np.cos(el) * np.sin(az), r * np.cos(el) * np.cos(az), r * np.sin(el), intensity]


@pytest.mark.parametrize("row,col", [(0, 0), (5, 100), (16, 1083), (31, 2165), (20, 1500)])
def test_point_lands_in_expected_pixel(row, col):
    yaw = 360.0 * col / FULL.n_columns + 180.0  # the real panoramas' convention
    pano = to_panorama(np.array([point(yaw, FULL.elevations[row], 20.0, 51.0)]), FULL)
    hits = np.argwhere(pano[0] > 0)
    assert hits.tolist() == [[row, col]]
    assert pano[0, row, col] == pytest.approx(20.0 / 100.0, rel=1e-5)
    assert pano[1, row, col] == pytest.approx(51.0 / 255.0, abs=1e-4)


def test_row_bins_are_centred_on_beams():
    # Half a beam spacing off the top beam still lands in row 0; beyond the FOV it drops.
    spacing = (HDL32E.fov_up - HDL32E.fov_down) / 31
    inside = to_panorama(np.array([point(180, HDL32E.fov_up + 0.45 * spacing, 10)]), FULL)
    outside = to_panorama(np.array([point(180, HDL32E.fov_up + 0.55 * spacing, 10)]), FULL)
    assert inside[0, 0].max() > 0 and outside.max() == 0


def test_nearest_return_wins_whatever_the_order():
    pts = np.array([point(200, 0.0, 30.0, 10.0), point(200, 0.0, 5.0, 200.0),
                    point(200, 0.0, 12.0, 90.0)], np.float32)
    for perm in ([0, 1, 2], [2, 1, 0], [1, 0, 2]):
        pano = to_panorama(pts[perm], FULL)
        assert pano[0].max() == pytest.approx(0.05, rel=1e-5)
        assert pano[1].max() == pytest.approx(200 / 255, abs=1e-4)
        assert (pano[0] > 0).sum() == 1


def test_empty_pixels_are_zero_and_bad_points_dropped():
    pts = np.array([point(10, 0, 0.3), point(10, 0, 150.0), [np.nan, 1, 1, 5], [np.inf, 0, 0, 1],
                    point(10, 40.0, 10.0)], np.float32)  # too close, too far, NaN, inf, above FOV
    pano = to_panorama(pts)
    assert pano.shape == (2, 32, 384) and pano.dtype == np.float32
    assert not pano.any()


def test_full_beam_grid_fills_panorama():
    pano = to_panorama(beam_grid_points(10.0))
    assert (pano[0] > 0).mean() >= 0.97
    assert np.allclose(pano[0][pano[0] > 0], 0.1, atol=1e-5)


def test_bilinear_resize_matches_torch():
    import torch
    import torch.nn.functional as F

    rng = np.random.default_rng(0)
    image = rng.random((2, 32, 2166)).astype(np.float32)
    from mpo_lightning.data.projection import resize_bilinear

    ours = resize_bilinear(image, 32, 384)
    ref = F.interpolate(torch.from_numpy(image)[None], size=(32, 384), mode="bilinear",
                        align_corners=False, antialias=False)[0].numpy()
    np.testing.assert_allclose(ours, ref, atol=1e-5)


def test_ring_field_sets_the_row():
    pts = np.array([point(180, 0.0, 10), point(180, 0.0, 10)], np.float32)
    pano = to_panorama(pts, FULL, rows=np.array([3, 30]))
    assert set(np.argwhere(pano[0] > 0)[:, 0]) == {3, 30}


def test_intensity_is_clipped_and_nan_intensity_reads_zero():
    pts = np.array([point(100, 0.0, 10, 300.0), point(140, 0.0, 10, -5.0), point(160, 0.0, 10, np.nan)],
                   np.float32)
    pano = to_panorama(pts, FULL)
    hits = np.argwhere(pano[0] > 0)
    assert len(hits) == 3
    assert sorted(pano[1][pano[0] > 0].tolist()) == [0.0, 0.0, 1.0]


def test_equal_ranges_resolve_the_same_whatever_the_order():
    pts = np.array([point(200, 0.0, 12.0, 90.0), point(200, 0.0, 12.0, 40.0)], np.float32)
    a, b = to_panorama(pts, FULL), to_panorama(pts[::-1], FULL)
    assert np.array_equal(a, b) and a[1].max() == pytest.approx(40 / 255, abs=1e-6)


def test_threads_get_their_own_scratch_buffers():
    from concurrent.futures import ThreadPoolExecutor

    from mpo_lightning.data import simulate_scan

    scans = [simulate_scan(c, 0, 0) for c in ("urban", "forest", "coast", "residential")]
    expected = [to_panorama(s) for s in scans]
    with ThreadPoolExecutor(4) as pool:
        for _ in range(3):
            got = list(pool.map(to_panorama, scans * 4))
            assert all(np.array_equal(g, expected[i % 4]) for i, g in enumerate(got))


def test_a_read_scan_projects_as_the_framework_reads_it():
    """``to_panorama(load_scan(path))`` is ``read_as_panorama``'s picture (rings and firings),
    with fewer horizontally isolated holes than its bare points binned by elevation."""
    from pathlib import Path

    from mpo_lightning.data import load_scan
    from mpo_lightning.data.inputs import read_as_panorama
    from tests.conftest import real_file

    path = real_file("nuscenes_n015_lidar_top.pcd.bin")
    scan = load_scan(path)
    pano = to_panorama(scan)
    np.testing.assert_array_equal(pano, read_as_panorama(Path(path), HDL32E)[0])

    def isolated(p):
        d = p[0]
        return float(((d == 0) & (np.roll(d, 1, 1) > 0) & (np.roll(d, -1, 1) > 0)).mean())

    assert isolated(pano) < 0.5 * isolated(to_panorama(scan.points))
    with pytest.raises(ValueError, match="the scan's own rings and firings are used"):
        to_panorama(scan, rows=scan.rows)


def test_the_projector_imports_nothing_above_it_and_sends_a_read_scan_up():
    """``data.projection`` is the bottom of the data layer (a robot runs it with NumPy alone):
    it imports only the sensors; a read scan is projected by the layer above it."""
    import ast
    from pathlib import Path

    from mpo_lightning.data import load_scan, projection
    from tests.conftest import real_file

    tree = ast.parse(Path(projection.__file__).read_text())
    relative = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.level}
    assert relative == {"sensors"}
    scan = load_scan(real_file("nuscenes_n015_lidar_top.pcd.bin"))
    with pytest.raises(TypeError, match="mpo_lightning.data.to_panorama"):
        projection.to_panorama(scan)
    np.testing.assert_array_equal(to_panorama(scan.points), projection.to_panorama(scan.points))

import json
import shutil

import numpy as np
import pytest

from mpo_lightning import CATEGORIES
from mpo_lightning.core.errors import ConfigError
from mpo_lightning.data import simulate_scan, to_panorama
from tests.conftest import real_file


def test_deterministic_and_shaped():
    a = simulate_scan("urban", 3, 7, seed=0)
    b = simulate_scan("urban", 3, 7, seed=0)
    assert a.dtype == np.float32 and a.ndim == 2 and a.shape[1] == 4 and len(a) > 20000
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, simulate_scan("urban", 3, 8, seed=0))
    assert not np.array_equal(a, simulate_scan("urban", 4, 7, seed=0))


def test_sensor_model_limits():
    pts = simulate_scan("forest", 0, 0)
    r = np.linalg.norm(pts[:, :3], axis=1)
    assert r.max() < 100.0
    # Returns off the vehicle itself come only from the lowest beam; projection drops them.
    elevation = np.degrees(np.arcsin(pts[:, 2] / r))
    # ... at one elevation: the nominal -30.67 deg plus this unit's offset of that laser
    roof = elevation[r < 0.5]
    assert (r < 0.5).any() and np.ptp(roof) < 0.02 and abs(roof.mean() + 30.67) < 0.3
    assert 0 <= pts[:, 3].min() and pts[:, 3].max() <= 255


@pytest.mark.parametrize("category", CATEGORIES)
def test_categories_look_like_their_descriptions(category):
    pano = np.mean([to_panorama(simulate_scan(category, s, 0)) for s in range(3)], axis=0)
    top_missing = (pano[0, :4] == 0).mean()
    assert (pano[0, -1] == 0).all()  # the lowest ring hits the vehicle, as in real panoramas
    if category == "parking_in":
        assert top_missing < 0.05  # a ceiling above: no sky
    if category == "coast":
        assert top_missing > 0.3  # open sky
    if category == "parking_out":  # open sky, less of it where buildings close a narrow lot in
        assert top_missing > 0.2
    depth = pano[0][pano[0] > 0]
    assert 0.01 < np.median(depth) < 0.3


def test_unknown_category():
    with pytest.raises(ConfigError, match="beach"):
        simulate_scan("beach", 0, 0)


def test_realism_against_every_real_scan(real_panorama, tmp_path):
    from mpo_lightning.data.synthetic.realism import compare, picture, table

    r = compare(real_panorama.parent, n_sets=3, n_scans=1)
    sample = r["real"][real_panorama.name]  # the Sparse MPO panorama: depth only
    closest = r["simulated"][sample["closest"]]
    assert sample["row_mae"] <= 0.10 and sample["intensity_q"] is None
    assert 0.5 <= closest["depth_q"][1] / sample["depth_q"][1] <= 2.0
    assert sample["missing_rows"][-1] == 1.0 and closest["missing_rows"][-1] == 1.0
    text = table(r)
    assert all(f"real {name}" in text for name in r["real"]) and "simulated urban" in text
    assert "sparse_mpo_angles_2x32x256.npy" not in r["real"]  # an angle grid, not a scan
    assert picture(real_panorama.parent, tmp_path / "realism.png").stat().st_size > 10_000
    # the simulated sensor randomised as data.randomize would: less speckle, a smoother texture
    smooth = compare(real_panorama.parent, n_sets=3, n_scans=1, randomize={"speckle": [0.1, 0.1]})
    for c in ("urban", "residential"):
        assert smooth["simulated"][c]["texture"][0] < 0.7 * r["simulated"][c]["texture"][0]


def test_rank_texture_tells_apart_speckle_and_rows():
    from mpo_lightning.data.synthetic.realism import rank_texture

    pano = np.zeros((1, 2, 32, 384), np.float32)
    pano[:, 0] = 0.5  # one surface everywhere
    pano[:, 1] = np.linspace(0.1, 0.9, 32)[:, None]  # each row its own level
    h, v, rows = rank_texture(pano)
    assert h == 0 and v == pytest.approx(1 / 32, rel=0.05) and rows > 0.25
    pano[:, 1] = np.random.default_rng(0).random((32, 384))  # speckle: ranks ~U(0, 1)
    h, v, rows = rank_texture(pano)
    assert h == pytest.approx(1 / 3, abs=0.01) and v == pytest.approx(1 / 3, abs=0.01) and rows < 0.05
    pano[:, 0, :, ::2] = 0.9  # a depth edge between every pair of columns: no surface to compare
    assert rank_texture(pano)[1] == pytest.approx(1 / 3, abs=0.01)  # vertical pairs remain


def test_porous_surfaces_show_what_lies_behind_their_gaps():
    """A ray through a fence's gap returns from the wall behind it, with the wall's material,
    range and triangle; glass and walls are not porous."""
    import open3d as o3d
    import open3d.core as o3c

    from mpo_lightning.data.synthetic.meshes import MeshParts
    from mpo_lightning.data.synthetic.scenes import PASS, M
    from mpo_lightning.data.synthetic.simulator import _cast, _Scene

    parts = MeshParts()
    for x, material in ((5.0, "fence"), (10.0, "wall")):  # vertical planes facing the rays
        v = np.array([[x, -50, -50], [x, 50, -50], [x, 50, 50], [x, -50, 50]], np.float32)
        parts.add(v, np.array([[0, 1, 2], [0, 2, 3]]), M[material])
    vertices, triangles, materials = parts.merged()
    raycaster = o3d.t.geometry.RaycastingScene()
    raycaster.add_triangles(o3c.Tensor(vertices), o3c.Tensor(triangles))
    rays = np.zeros((4000, 6), np.float32)
    rays[:, 3] = 1.0  # all along +x from the origin
    t, material, _, triangle = _cast(_Scene(raycaster, materials, (0, 1), 1), rays,
                                     np.random.default_rng(0))
    behind = material == M["wall"]
    assert (triangle[behind] >= 2).all() and (triangle[~behind] < 2).all()  # the triangle it met
    assert PASS[M["wall"]] == 0 and PASS[M["glass"]] == 0
    assert abs(behind.mean() - PASS[M["fence"]]) < 0.03
    np.testing.assert_allclose(t[behind], 10.0, atol=1e-4)
    np.testing.assert_allclose(t[~behind], 5.0, atol=1e-4)
    assert (material[~behind] == M["fence"]).all()


def _ground_plane(tilt: float = 0.0, height: float = 1.8):
    """The HDL-32E's rays onto the plane z = -height + tilt * x (and nothing else), projected."""
    from mpo_lightning.data.projection import HDL32E, beam_directions, to_panorama

    d = beam_directions(HDL32E).astype(np.float64)
    t = -height / (d[:, 2] - tilt * d[:, 0])  # z = t dz = -height + tilt * t dx
    hit = (t > 0) & (t < 90)
    return to_panorama(np.column_stack([d[hit] * t[hit, None], np.full(hit.sum(), 50.0)]).astype(np.float32))


def test_geometry_stats_count_the_ground_the_sky_and_the_ranges():
    from mpo_lightning.data.synthetic.realism import RANGE_EDGES, geometry_stats

    flat = geometry_stats(_ground_plane()[None])
    assert flat["sky"] == 1.0 and flat["ground"] > 0.97  # nothing above the horizon: open sky
    assert flat["ranges"].sum() == pytest.approx(1.0) and len(flat["ranges"]) == len(RANGE_EDGES) - 1
    assert flat["ranges"][0] > 0.3  # the lowest rings meet the road within 5 m
    # a sensor pitched by ~6 degrees: the road rises 1 m over 10 m ahead, falls behind; a
    # floor per azimuth sector still calls it ground, where one height band would not
    tilted = geometry_stats(_ground_plane(tilt=0.1)[None])
    assert tilted["ground"] > 0.85
    walls = _ground_plane()
    walls[0, :, :] = np.where(walls[0] > 0, np.minimum(walls[0], 0.045), 0.045)  # a wall 4.5 m all round
    boxed = geometry_stats(walls[None])
    assert boxed["sky"] == 0.0 and boxed["ranges"][0] > 0.9 and boxed["ground"] < flat["ground"]


def test_realism_sets_each_labelled_scan_beside_its_category_in_each_world(tmp_path):
    from mpo_lightning import realism

    for f in ("hdl32e_indoor.pcd", "kitti_seq00_000000.bin"):
        shutil.copy2(real_file(f), tmp_path / f)
    (tmp_path / "l.csv").write_text("file,category,sensor\nhdl32e_indoor.pcd,parking_in,hdl32e\n"
                                    "kitti_seq00_000000.bin,residential,hdl64e\n")
    out = tmp_path / "g.json"
    assert realism.main([f"labels={tmp_path / 'l.csv'}", "sets=1", "scans=1", f"json={out}"]) == 0
    rows = json.loads(out.read_text())
    assert [(r["category"], r["sensor"]) for r in rows] == [("parking_in", "hdl32e"),
                                                            ("residential", "hdl64e")]
    for r in rows:
        assert set(r) >= {"real", "embedded", "heldout"} and r["heldout"]["row_mae"] >= 0
        assert r["embedded"]["ranges"] != r["heldout"]["ranges"]  # two worlds, two scenes
    assert rows[0]["real"]["sky"] < 0.1  # indoors: a ceiling above

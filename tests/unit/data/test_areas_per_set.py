"""More areas a set (``data.randomize.areas_per_set``): a set's scans spread over k layouts of
its category, each from a generator of its own, and nothing else changed."""

import numpy as np
import pytest

from mpo_lightning.core.errors import ConfigError
from mpo_lightning.data.projection import HDL32E
from mpo_lightning.data.synthetic import simulator
from mpo_lightning.data.synthetic.build import _simulate_set, synthetic_fingerprint


def test_areas_per_set_is_checked_and_one_is_the_default():
    assert simulator.check_randomize({"areas_per_set": 3}) == {"areas_per_set": 3}
    assert simulator.check_randomize({"areas_per_set": 1}) == {}  # one area a set: off
    assert synthetic_fingerprint("tiny", 0, HDL32E, {"areas_per_set": 1}) == synthetic_fingerprint("tiny", 0)
    assert synthetic_fingerprint("tiny", 0, HDL32E, {"areas_per_set": 3}) != synthetic_fingerprint("tiny", 0)
    for bad in (0, 17, 2.5, True, "3"):
        with pytest.raises(ConfigError, match="data.randomize.areas_per_set"):
            simulator.check_randomize({"areas_per_set": bad})


def test_scan_i_is_of_area_i_mod_k_and_area_zero_is_the_sets_own():
    assert [simulator.scan_area(2, i, 3) for i in range(7)] == [
        (2, 0), (12, 0), (22, 0), (2, 1), (12, 1), (22, 1), (2, 2)]
    assert [simulator.scan_area(4, i) for i in range(3)] == [(4, 0), (4, 1), (4, 2)]


def test_a_set_of_k_areas_builds_k_layouts_and_keeps_its_first_scan(monkeypatch):
    built = []
    builders = dict(simulator.BUILDERS)

    def recorded(category):
        def build(rng, **kwargs):
            built.append((category, rng.bit_generator.state["state"]["state"]))
            return builders[category](rng, **kwargs)
        return build

    monkeypatch.setattr(simulator, "BUILDERS", {c: recorded(c) for c in builders})
    simulator._scene.cache_clear()
    one, rows_one, _ = _simulate_set("urban", 2, 6, 0, HDL32E)
    assert len(built) == 1
    simulator._scene.cache_clear()
    three, rows_three, _ = _simulate_set("urban", 2, 6, 0, HDL32E, {"areas_per_set": 3})
    simulator._scene.cache_clear()
    assert len(built) == 4 and len({state for _, state in built[1:]}) == 3
    assert built[1] == built[0]  # area 0 is the set's own area, drawn as before
    assert [r[:3] for r in rows_three] == [r[:3] for r in rows_one]  # the same scans of the same set
    np.testing.assert_array_equal(three[0], one[0])  # scan 0: area 0, at the start of its drive
    for i in (1, 2, 3):  # other areas, or area 0 further along its drive than scan i of one area
        assert not np.array_equal(three[i], one[i])


def test_more_areas_than_the_scene_cache_holds_build_each_area_once(monkeypatch):
    from mpo_lightning.data.projection import to_panorama

    built = []
    builders = dict(simulator.BUILDERS)

    def build(rng, **kwargs):
        built.append(1)
        return builders["coast"](rng, **kwargs)

    monkeypatch.setattr(simulator, "BUILDERS", {**builders, "coast": build})
    simulator._scene.cache_clear()
    k = simulator._scene.cache_info().maxsize + 2  # scan i is of area i mod k: in index order
    out, rows, _ = _simulate_set("coast", 1, k + 2, 0, HDL32E, {"areas_per_set": k})  # each would be lost
    assert len(built) == k  # area by area: each built once
    assert [r[2] for r in rows] == list(range(k + 2))
    last = simulator.simulate_scan("coast", 1, k + 1, 0, HDL32E, areas_per_set=k)
    np.testing.assert_array_equal(out[k + 1], to_panorama(last, HDL32E).astype(np.float16))
    simulator._scene.cache_clear()


def test_the_heldout_world_refuses_it():
    from mpo_lightning.api.heldout import check_sensing

    with pytest.raises(ConfigError, match="randomize.areas_per_set: a scene option"):
        check_sensing({"areas_per_set": 3})

"""Scene variety (``data.randomize.variety``, data/synthetic/variety.py): more layouts per
category for a share of the embedded world's areas, and nothing else changed."""

import numpy as np
import pytest

from mpo_lightning import CATEGORIES
from mpo_lightning.core.errors import ConfigError
from mpo_lightning.data.projection import HDL32E
from mpo_lightning.data.synthetic import heldout, scenes, simulator, variety
from mpo_lightning.data.synthetic.build import _simulate_set, synthetic_fingerprint
from tests.helpers import assert_valid_area

LAYOUTS = {"coast": 4, "forest": 4, "parking_in": 3, "parking_out": 4, "residential": 4, "urban": 4}


@pytest.mark.parametrize("category", CATEGORIES)
def test_every_layout_is_drawn_and_builds_a_valid_area(category, monkeypatch):
    drawn = []
    draw = variety._layout

    def recorded(rng, names):
        drawn.append(draw(rng, names))
        return drawn[-1]

    monkeypatch.setattr(variety, "_layout", recorded)
    sizes = {assert_valid_area(variety.BUILDERS[category](np.random.default_rng([0, s])), scenes.LENGTH)
             for s in range(24)}
    assert len(set(drawn)) == LAYOUTS[category]  # each of its layouts, over 24 areas
    assert len(sizes) > 12


def test_variety_takes_a_share_of_areas_and_leaves_the_others_as_they_were():
    assert simulator.check_randomize({"variety": 0.5}) == {"variety": 0.5}
    with pytest.raises(ConfigError, match="data.randomize.variety"):
        simulator.check_randomize({"variety": 1.5})
    assert synthetic_fingerprint("tiny", 0, HDL32E, {"variety": 0.5}) != synthetic_fingerprint("tiny", 0)
    for category in CATEGORIES:
        taken = [s for s in range(40) if simulator.is_variety_area(category, s, 0, 0.5)]
        assert len(taken) == 20 and sum(s < 10 for s in taken) == 5  # its share of every ten
        assert set(taken) <= {s for s in range(40) if simulator.is_variety_area(category, s, 0, 0.8)}
    simulator._scene.cache_clear()
    kept = next(s for s in range(40) if not simulator.is_variety_area("forest", s, 0, 0.5))
    np.testing.assert_array_equal(simulator.simulate_scan("forest", kept, 3, variety=0.5),
                                  simulator.simulate_scan("forest", kept, 3))
    taken = next(s for s in range(40) if simulator.is_variety_area("forest", s, 0, 0.5))
    a = simulator.simulate_scan("forest", taken, 3, variety=0.5)
    b = simulator.simulate_scan("forest", taken, 3)
    assert len(a) != len(b) or not np.allclose(a, b)
    # an area drawn for both options is a variety area: no open street inside it
    both = next(s for s in range(40) if simulator.is_variety_area("urban", s, 0, 0.5)
                and simulator.is_open_street("urban", s, 0, 0.5))
    np.testing.assert_array_equal(simulator.simulate_scan("urban", both, 1, variety=0.5, open_streets=0.5),
                                  simulator.simulate_scan("urban", both, 1, variety=0.5))
    simulator._scene.cache_clear()


def test_the_embedded_world_reaches_variety_only_where_asked_and_never_the_heldout_world(monkeypatch):
    def refuse(rng, **_):
        raise AssertionError("a builder was called")

    monkeypatch.setattr(heldout, "BUILDERS", {c: refuse for c in CATEGORIES})
    simulator._scene.cache_clear()
    for category in CATEGORIES:  # every area a variety area: its own builders, none held out
        panoramas, rows, _ = _simulate_set(category, 1, 1, 0, HDL32E, {"variety": 1.0})
        assert panoramas.shape == (1, 2, 32, 384) and rows[0][3].startswith("synthetic:")
    monkeypatch.setattr(variety, "BUILDERS", {c: refuse for c in CATEGORIES})
    simulator._scene.cache_clear()
    _simulate_set("coast", 1, 1, 0, HDL32E)  # off: the default areas only
    with pytest.raises(AssertionError, match="builder was called"):
        _simulate_set("coast", 1, 1, 0, HDL32E, {"variety": 1.0})
    with pytest.raises(AssertionError, match="builder was called"):  # never for the held-out world
        _simulate_set("coast", 1, 1, 0, HDL32E, {"variety": 1.0}, world="heldout")
    simulator._scene.cache_clear()


def test_a_coast_keeps_its_sea_and_a_track_is_narrow():
    """What the definitions name: every coast layout leaves the sea side open (nothing stands
    or lies past its shore, quay or dunes, while the land side's ground runs out of range), a
    forest track is a narrow unpaved road."""
    for set_index in range(16):
        v, _, _ = variety.coast(np.random.default_rng([1, set_index])).parts.merged()
        assert v[:, 1].min() > -75.0 and v[:, 1].max() >= scenes.FAR
    widths = []
    for set_index in range(40):
        layout = variety._layout(np.random.default_rng([2, set_index]),
                                 ("clearing", "track", "conifers", "cut bank"))
        v, t, m = variety.forest(np.random.default_rng([2, set_index])).parts.merged()
        if layout == "track":
            widths.append(np.ptp(v[t][m == scenes.M["sand"]][:, :, 1]))
    assert widths and max(widths) <= 5.0 + 1e-3

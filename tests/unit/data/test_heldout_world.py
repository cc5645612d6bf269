"""The held-out world (data/synthetic/heldout.py): its own areas, reached only where asked,
never trained or validated on."""

import numpy as np
import pytest

from mpo_lightning import CATEGORIES
from mpo_lightning.core.errors import ConfigError
from mpo_lightning.data.projection import HDL32E
from mpo_lightning.data.synthetic import heldout, simulator
from mpo_lightning.data.synthetic.build import _simulate_set, synthetic_fingerprint
from tests.helpers import assert_valid_area


@pytest.mark.parametrize("category", CATEGORIES)
def test_every_category_has_areas_of_several_kinds_inside_the_drive(category):
    sizes = [assert_valid_area(heldout.BUILDERS[category](np.random.default_rng([0, s])), heldout.SPAN)
             for s in range(6)]
    assert len(set(sizes)) > 3  # areas differ from each other, not one layout repeated


def test_the_worlds_differ_for_the_same_area_and_scan():
    simulator._scene.cache_clear()
    a = simulator.simulate_scan("urban", 2, 5, seed=0)
    b = simulator.simulate_scan("urban", 2, 5, seed=0, world="heldout")
    again = simulator.simulate_scan("urban", 2, 5, seed=0, world="heldout")
    assert np.array_equal(b, again)  # deterministic in its arguments
    assert len(a) != len(b) or not np.allclose(a, b)
    assert synthetic_fingerprint("tiny", 0) != synthetic_fingerprint("tiny", 0, world="heldout")


def test_only_the_heldout_world_reaches_its_builders(monkeypatch):
    def refuse(rng, **_):
        raise AssertionError("a held-out builder was called")

    monkeypatch.setattr(heldout, "BUILDERS", {c: refuse for c in CATEGORIES})
    simulator._scene.cache_clear()
    for category in CATEGORIES:  # the embedded world, as training simulates it
        panoramas, rows, _ = _simulate_set(category, 1, 1, 0, HDL32E)
        assert panoramas.shape == (1, 2, 32, 384) and rows[0][3].startswith("synthetic:")
    with pytest.raises(AssertionError, match="held-out builder"):
        _simulate_set("forest", 1, 1, 0, HDL32E, world="heldout")
    simulator._scene.cache_clear()


def test_training_and_validation_refuse_the_heldout_world(tmp_path):
    from mpo_lightning.data.datamodule import MPODataModule

    dm = MPODataModule(preset="tiny", cache_dir=str(tmp_path), world="heldout", on_device=False)
    assert dm._cache_path().name == "heldout-tiny-seed0"
    for stage in ("fit", "validate"):
        with pytest.raises(ConfigError, match="data.world=heldout is never trained or validated on"):
            dm.setup(stage)
    assert list(tmp_path.iterdir()) == []  # refused before anything was simulated
    with pytest.raises(ConfigError, match="data.world='moon'"):
        MPODataModule(world="moon")

"""``data.reflectance=rank``: each scan's reflectance as its rank among the scan's returns, so
that sensors whose intensities live on other scales meet on one; the same transform on the
training cache and on a real scan read for a checkpoint."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from mpo_lightning.core.errors import ConfigError
from mpo_lightning.data.datamodule import MPODataModule
from mpo_lightning.data.inputs import model_input, rank_reflectance, read_as_panorama
from mpo_lightning.data.sensors import make_sensor
from tests.conftest import real_file


def test_a_rank_is_the_fraction_of_darker_returns_with_ties_counted_half():
    panos = np.ones((2, 2, 2, 3), np.float32)
    panos[0, 0, 0, 0] = 0.0  # no return: stays 0 and is not counted
    panos[0, 1] = [[0.5, 0.1, 0.1], [0.2, 0.9, 0.3]]
    panos[1, 1] = [[0.03, 0.01, 0.02], [0.04, 0.05, 0.06]]  # another scan: ranked on its own
    out = rank_reflectance(panos)
    # scan 0, five returns: 0.1 twice -> (0 + 2) / 10; 0.2 -> (2 + 3) / 10; 0.3 -> 0.7; 0.9 -> 0.9
    np.testing.assert_allclose(out[0, 1], [[0.0, 0.2, 0.2], [0.5, 0.9, 0.7]], atol=1e-6)
    np.testing.assert_allclose(out[1, 1], [[5, 1, 3], [7, 9, 11]] / np.float32(12), atol=1e-6)
    np.testing.assert_array_equal(out[:, 0], panos[:, 0])  # depth untouched


def test_a_rank_does_not_see_the_sensors_intensity_scale():
    """The nuScenes scan with its intensities x 1/8 gives the same input, where the raw scale
    gives another; so, up to values that float32 rounding makes equal, does any increasing map."""
    hp = {"modality": "both", "input_reflectance": "rank"}
    pano, has, _, _ = read_as_panorama(real_file("nuscenes_n015_lidar_top.pcd.bin"), make_sensor("hdl32e"))
    dim, bright = pano.copy(), pano.copy()
    dim[1] *= 0.125  # exact in binary: no two values become one
    bright[1] = np.sqrt(bright[1])
    ranked = model_input(pano, has, hp, "scan")
    torch.testing.assert_close(model_input(dim, has, hp, "scan"), ranked, rtol=0, atol=0)
    assert float((model_input(bright, has, hp, "scan") - ranked).abs().mean()) < 1e-3
    for other in (dim, bright):
        assert not torch.equal(model_input(other, has, {"modality": "both"}, "scan"),
                               model_input(pano, has, {"modality": "both"}, "scan"))
    returns = pano[0] > 0
    r = ranked[1].numpy()
    assert abs(float(np.median(r[returns])) - 0.5) < 0.02 and (r[~returns] == 0).all()


def test_the_training_cache_is_ranked_as_a_real_scan_is(cache_dir):
    loaded = {}
    for mode in ("raw", "rank"):
        dm = MPODataModule(preset="tiny", cache_dir=str(cache_dir), modality="both", reflectance=mode)
        dm.prepare_data()
        dm.setup()
        loaded[mode] = dm.tensors("test")[0].float()
    raw, ranked = loaded["raw"].numpy(), loaded["rank"].numpy()
    np.testing.assert_array_equal(ranked[:, 0], raw[:, 0])
    expected = np.stack([model_input(p, True, {"modality": "both", "input_reflectance": "rank"}, "x")
                         .numpy() for p in raw])
    np.testing.assert_allclose(ranked, expected, atol=1e-3)  # float16 in the cache
    assert not np.allclose(ranked[:, 1], raw[:, 1], atol=1e-2)


@pytest.mark.parametrize("kwargs, match", [
    ({"reflectance": "quantile"}, "data.reflectance='quantile': choose raw or rank"),
    ({"reflectance": "rank", "augment": {"intensity_gain": [0.5, 2]}}, "data.augment.intensity_gain"),
])
def test_a_bad_reflectance_setting_is_refused_naming_its_key(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        MPODataModule(modality="both", **kwargs)

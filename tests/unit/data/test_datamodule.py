import pytest
import torch

from mpo_lightning.core.errors import ConfigError
from mpo_lightning.data.datamodule import MPODataModule


@pytest.mark.parametrize("modality,channels", [("depth", 1), ("reflectance", 1), ("both", 2)])
def test_shapes_per_modality(cache_dir, modality, channels):
    dm = MPODataModule(preset="tiny", cache_dir=str(cache_dir), modality=modality, fold=2,
                       batch_size=8)
    dm.prepare_data()
    dm.setup("fit")
    x, y = next(iter(dm.train_dataloader()))
    assert x.shape == (8, channels, 32, 384) and x.dtype == torch.float32
    assert y.dtype == torch.int64 and 0 <= int(y.min()) and int(y.max()) < 6
    assert dm.counts["test"] == 6 * 4  # tiny: 4 scans per set, one set per category
    assert sum(dm.counts.values()) == 6 * 10 * 4
    xt, _ = next(iter(dm.test_dataloader()))
    assert 0 <= float(xt.min()) and float(xt.max()) <= 1


def test_depth_and_reflectance_are_different_channels(cache_dir):
    data = {}
    for m in ("depth", "reflectance", "both"):
        dm = MPODataModule(preset="tiny", cache_dir=str(cache_dir), modality=m)
        dm.prepare_data()
        dm.setup()
        data[m] = next(iter(dm.test_dataloader()))[0]
    torch.testing.assert_close(data["both"][:, 0:1], data["depth"])
    torch.testing.assert_close(data["both"][:, 1:2], data["reflectance"])
    assert not torch.allclose(data["depth"], data["reflectance"])


def test_bad_modality():
    with pytest.raises(ConfigError, match="data.modality"):
        MPODataModule(modality="rgb")


def test_no_training_batch_holds_a_single_scan(cache_dir):
    """fc1's BatchNorm1d cannot train on one scan: a lone last batch waits for the next epoch
    (a small labelled set hits this: 5 scans in batches of 4); a last batch of two is kept."""
    for bs, sizes in ((191, [191]), (190, [190, 2])):
        dm = MPODataModule(preset="tiny", cache_dir=str(cache_dir), batch_size=bs)
        dm.prepare_data()
        dm.setup()
        assert dm.counts["train"] == 192
        assert [len(y) for _, y in dm.train_dataloader()] == sizes
    assert [len(y) for _, y in dm.test_dataloader()] == [24]  # evaluation keeps every scan

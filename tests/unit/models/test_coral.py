"""``data.target``: Deep CORAL between the batch's fc1 features and unlabelled target scans'."""

from __future__ import annotations

import lightning as L
import numpy as np
import pytest
import torch

from mpo_lightning.core.errors import ConfigError
from mpo_lightning.models.coral import coral_loss
from tests.conftest import real_file


def test_coral_is_the_covariance_distance_over_4_d_squared():
    rng = np.random.default_rng(0)
    s, t = rng.normal(size=(40, 3)), rng.normal(size=(30, 3)) * [1.0, 2.0, 0.5]
    want = ((np.cov(s.T) - np.cov(t.T)) ** 2).sum() / (4 * 3 ** 2)
    assert float(coral_loss(torch.tensor(s), torch.tensor(t))) == pytest.approx(want, rel=1e-5)
    # hand: 1-D, unbiased variances 2 (values -1, 1) and 8 (-2, 2): (2 - 8)^2 / (4 x 1) = 9
    assert float(coral_loss(torch.tensor([[-1.0], [1.0]]), torch.tensor([[-2.0], [2.0]]))) == 9.0
    assert float(coral_loss(torch.tensor(s), torch.tensor(s + 5.0))) == pytest.approx(0, abs=1e-9)


def _fit(cache_dir, model: str = "vgg", **data):
    from mpo_lightning.data.datamodule import MPODataModule
    from mpo_lightning.models import create
    from mpo_lightning.models.module import PlaceClassifier

    dm = MPODataModule(preset="tiny", cache_dir=str(cache_dir), batch_size=16, on_device=False, **data)
    module = PlaceClassifier(create(model, in_channels=1, num_classes=6, width=0.125), model_name=model)
    trainer = L.Trainer(max_steps=3, logger=False, enable_checkpointing=False, enable_progress_bar=False,
                        enable_model_summary=False, limit_val_batches=0, accelerator="cpu")
    trainer.fit(module, datamodule=dm)
    return trainer, dm


def test_a_target_adds_coral_on_its_unlabelled_scans_and_is_off_when_off(cache_dir):
    trainer, dm = _fit(cache_dir, target=str(real_file("hdl32e_road.pcap")), target_weight=0.5)
    assert dm.target_x.shape == (5, 1, 32, 384)  # the pcap's five rotations, read without labels
    assert float(trainer.callback_metrics["train/coral"]) > 0
    off, dm_off = _fit(cache_dir)
    assert "train/coral" not in off.callback_metrics and dm_off.target_x is None
    with pytest.raises(ConfigError, match="data.target_weight=-1"):
        _fit(cache_dir, target=str(real_file("hdl32e_road.pcap")), target_weight=-1)


def test_a_model_without_fc1_is_refused(cache_dir):
    with pytest.raises(ConfigError, match="data.target aligns fc1's features \\(CORAL\\): resnet20"):
        _fit(cache_dir, model="resnet20", target=str(real_file("hdl32e_road.pcap")))

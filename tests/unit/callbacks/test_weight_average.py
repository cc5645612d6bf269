"""``optim.average_from``: the weights a run keeps are the mean of its weights over the steps
from that share of training on, in the checkpoints as after fit, and a killed run resumes to
the same mean."""

import lightning as L
import pytest
import torch
from torch import nn
from torch.utils.data import DataLoader, TensorDataset

from mpo_lightning.callbacks import WeightAverage, averaging
from mpo_lightning.core.errors import ConfigError
from mpo_lightning.models.module import PlaceClassifier

STEPS_PER_EPOCH, EPOCHS = 4, 4


class _Tiny(nn.Module):
    def __init__(self):
        super().__init__()
        self.norm = nn.BatchNorm2d(1)  # its running statistics are averaged too
        self.fc = nn.Linear(8, 6)

    def forward(self, x):
        return self.fc(self.norm(x).flatten(1))


class _Record(L.Callback):
    """The trained weights after every optimiser step."""

    def __init__(self):
        self.seen = []

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx):
        self.seen.append(pl_module.net.fc.weight.detach().clone())


class _Kill(L.Callback):
    """Stops the run after ``epochs`` epochs, their checkpoint written, as a killed run."""

    def __init__(self, epochs):
        self.epochs = epochs

    def on_train_epoch_end(self, trainer, pl_module):
        trainer.should_stop = trainer.current_epoch + 1 >= self.epochs


def _data():
    g = torch.Generator().manual_seed(0)
    x = torch.randn(STEPS_PER_EPOCH * 8, 1, 2, 4, generator=g)
    return DataLoader(TensorDataset(x, torch.arange(len(x)) % 6), batch_size=8, shuffle=False)


def _fit(tmp_path, kill=None, share=0.5, ckpt_path=None, record=None):
    torch.manual_seed(0)
    module = PlaceClassifier(_Tiny(), lr=0.5, schedule="cosine", average_from=share)
    module.log = lambda *a, **k: None
    save = L.pytorch.callbacks.ModelCheckpoint(dirpath=tmp_path, filename="last", every_n_epochs=1,
                                               enable_version_counter=False)
    extra = [*([record] if record else []), *([_Kill(kill)] if kill else [])]
    trainer = L.Trainer(max_epochs=EPOCHS, logger=False, enable_progress_bar=False,
                        enable_model_summary=False, limit_val_batches=0,
                        callbacks=[*averaging(share), save, *extra])
    trainer.fit(module, train_dataloaders=_data(), ckpt_path=ckpt_path)
    return module, trainer


def test_the_kept_weights_are_the_mean_over_the_second_half(tmp_path):
    record = _Record()
    module, trainer = _fit(tmp_path, record=record)
    first = STEPS_PER_EPOCH * EPOCHS // 2
    mean = torch.stack(record.seen[first:]).mean(0)
    assert len(record.seen) == STEPS_PER_EPOCH * EPOCHS
    assert torch.allclose(module.net.fc.weight, mean, atol=1e-6)
    assert not torch.allclose(module.net.fc.weight, record.seen[-1], atol=1e-3)  # not the last step
    saved = torch.load(tmp_path / "last.ckpt", weights_only=False)
    assert torch.allclose(saved["state_dict"]["net.fc.weight"], mean, atol=1e-6)  # what predict loads
    assert torch.allclose(saved["current_model_state"]["net.fc.weight"], record.seen[-1])
    module.net.fc.weight.data.zero_()  # the test loads the checkpoint: the mean, not the last step
    trainer.test(module, dataloaders=_data(), ckpt_path=tmp_path / "last.ckpt", weights_only=False)
    assert torch.allclose(module.net.fc.weight, mean, atol=1e-6)


def test_a_checkpoint_before_averaging_keeps_the_trained_weights(tmp_path):
    record = _Record()
    _fit(tmp_path, kill=1, record=record)  # the first of four epochs, before the averaged half
    saved = torch.load(tmp_path / "last.ckpt", weights_only=False)
    assert "averaging_state" not in saved
    assert torch.allclose(saved["state_dict"]["net.fc.weight"], record.seen[-1])


def test_a_killed_run_resumes_to_the_same_mean(tmp_path):
    whole, _ = _fit(tmp_path / "whole")
    for stop in (1, 3):  # before averaging began, and in the middle of it
        _fit(tmp_path / f"cut{stop}", kill=stop)
        resumed, _ = _fit(tmp_path / f"cut{stop}", ckpt_path=tmp_path / f"cut{stop}" / "last.ckpt")
        assert torch.allclose(resumed.net.fc.weight, whole.net.fc.weight, atol=1e-6), stop
        assert torch.allclose(resumed.net.norm.running_mean, whole.net.norm.running_mean, atol=1e-6)


def test_off_by_default_and_refused_outside_zero_to_one():
    assert averaging(None) == [] and isinstance(averaging(0.0)[0], WeightAverage)
    for bad in (1.0, -0.1, "half"):
        with pytest.raises(ConfigError, match="optim.average_from="):
            averaging(bad)
        with pytest.raises(ConfigError, match="optim.average_from="):
            PlaceClassifier(_Tiny(), average_from=bad)

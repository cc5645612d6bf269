"""Progress and pacing: a run written to a file says how far it is (one line per epoch, none on
a terminal), and a stream gives its reader a core only where the reader is the slower side."""

from __future__ import annotations

import io
import logging

import lightning as L
import torch
from torch.utils.data import DataLoader, TensorDataset

from mpo_lightning.callbacks import EpochLines


class _Tiny(L.LightningModule):
    def __init__(self):
        super().__init__()
        self.fc = torch.nn.Linear(4, 2)

    def training_step(self, batch, _):
        x, y = batch
        loss = torch.nn.functional.cross_entropy(self.fc(x), y)
        self.log("train/loss", loss, on_step=True, on_epoch=True)  # as our module logs it
        return loss

    def configure_optimizers(self):
        return torch.optim.SGD(self.parameters(), lr=0.1)


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def _fit(stream, epochs=3):
    data = DataLoader(TensorDataset(torch.randn(8, 4), torch.randint(0, 2, (8,))), batch_size=4)
    L.Trainer(max_epochs=epochs, logger=False, enable_checkpointing=False, enable_progress_bar=False,
              enable_model_summary=False, callbacks=[EpochLines(stream)]).fit(_Tiny(), data)


def test_one_line_per_epoch_in_a_log_and_none_on_a_terminal(caplog):
    with caplog.at_level(logging.INFO, logger="mpo_lightning.train"):
        _fit(io.StringIO())
    lines = [r.getMessage() for r in caplog.records if r.getMessage().startswith("epoch ")]
    assert [line.split(":")[0] for line in lines] == ["epoch 1/3", "epoch 2/3", "epoch 3/3"]
    assert "an epoch, ~" in lines[0] and "left" in lines[0]
    assert lines[0].count("train/loss") == 1  # the epoch's mean, not also the last step's
    caplog.clear()
    with caplog.at_level(logging.INFO, logger="mpo_lightning.train"):
        _fit(_Terminal())
    assert not [r for r in caplog.records if r.getMessage().startswith("epoch ")]


def test_the_reader_gets_a_core_only_where_it_is_the_slower_side():
    from mpo_lightning.api.rows import _ThreadShare

    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        share = _ThreadShare()
        share.update(reader_s=0.1, forward_s=0.5)  # forward-bound (fp32 without fast bf16)
        assert torch.get_num_threads() == 2
        share.update(reader_s=0.12, forward_s=0.04)  # reader-bound (bf16 on AMX)
        assert torch.get_num_threads() == 1
        share.update(reader_s=0.12, forward_s=0.2)  # on one thread: ~0.1 on two, still reader-bound
        assert torch.get_num_threads() == 1
        share.update(reader_s=0.12, forward_s=0.4)  # ~0.2 on two: forward-bound again
        assert torch.get_num_threads() == 2
        share.update(reader_s=0.12, forward_s=0.04)
        share.restore()
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)

"""``optim.average_from``: the weights kept are the running mean of the weights over the last
part of training (SWA's equal-weight mean, Izmailov et al. 2018; the simple moving average of
Arpit et al. 2022, one of the few methods that beat plain training on DomainBed)."""

from __future__ import annotations

from lightning.pytorch.callbacks import WeightAveraging
from lightning.pytorch.trainer.states import TrainerFn

from ..core.errors import ConfigError


def check_average_from(share) -> float | None:
    """``share`` as a float in [0, 1), or None (off); anything else is refused by key."""
    if share is None:
        return None
    try:
        share = float(share)
    except (TypeError, ValueError):
        share = -1.0
    if not 0 <= share < 1:
        raise ConfigError(f"optim.average_from={share}: a share of the training steps in [0, 1) "
                          "after which the weights are averaged (null: off)")
    return share


def averaging(share) -> list:
    """The callbacks a run of ``optim.average_from=share`` trains with: none when it is off."""
    return [] if check_average_from(share) is None else [WeightAverage(share)]


class WeightAverage(WeightAveraging):
    """Lightning's equal-weight average of the weights and of batch norm's running statistics,
    over every optimiser step from ``share`` of the run's steps on. Validation, test, the
    checkpoints and so predict and the exports see the mean; the weights being trained
    travel in the checkpoints beside it, so a killed run resumes both."""

    def __init__(self, share: float):
        super().__init__(use_buffers=True)
        self.share = check_average_from(share)
        self.first_step = 0

    def setup(self, trainer, pl_module, stage: str) -> None:
        super().setup(trainer, pl_module, stage)
        if stage == "fit":
            self.first_step = int(self.share * max(int(trainer.estimated_stepping_batches), 1))

    def should_update(self, step_idx: int | None = None, epoch_idx: int | None = None) -> bool:
        return step_idx is not None and step_idx >= self.first_step

    def averaged_steps(self) -> int:
        return 0 if self._average_model is None else int(self._average_model.n_averaged)

    # Before the first averaged step the mean is the initial weights: a checkpoint then keeps the
    # weights being trained, as without averaging, and resumes as one written without it.
    def on_save_checkpoint(self, trainer, pl_module, checkpoint) -> None:
        if self.averaged_steps():
            super().on_save_checkpoint(trainer, pl_module, checkpoint)

    def on_load_checkpoint(self, trainer, pl_module, checkpoint) -> None:
        if trainer.state.fn != TrainerFn.FITTING:  # test after fit: the mean, as the file holds
            return  # (Lightning's own hook would load the weights being trained over it)
        if "averaging_state" in checkpoint:
            super().on_load_checkpoint(trainer, pl_module, checkpoint)
        elif self._average_model is not None:  # written before averaging began: start afresh
            self._average_model.module.load_state_dict(checkpoint["state_dict"], strict=False)

    def on_validation_epoch_start(self, trainer, pl_module) -> None:
        if self.averaged_steps():  # validate the mean once there is one
            super().on_validation_epoch_start(trainer, pl_module)

    def on_validation_epoch_end(self, trainer, pl_module) -> None:
        if self.averaged_steps():
            super().on_validation_epoch_end(trainer, pl_module)

    def on_train_end(self, trainer, pl_module) -> None:
        if self.averaged_steps():
            super().on_train_end(trainer, pl_module)

"""The test's confusion matrix and per-category accuracy (torchmetrics), its figure in
TensorBoard and the run's ``figures/``, and both in ``metrics.json``."""

from __future__ import annotations

from pathlib import Path

from torchmetrics.classification import MulticlassConfusionMatrix

from ..viz.figures import publish
from .report import Reports


class ConfusionMatrix(Reports):
    def __init__(self):
        self.matrix: MulticlassConfusionMatrix | None = None
        self.results: dict = {}

    def on_test_epoch_start(self, trainer, pl_module) -> None:
        # here, not in setup: the module is on its device only once the loop starts
        self.matrix = MulticlassConfusionMatrix(len(pl_module.class_names), validate_args=False
                                                ).to(pl_module.device)

    def on_test_batch_end(self, trainer, pl_module, outputs, batch, batch_idx, dataloader_idx=0):
        self.matrix.update(outputs["outputs"], batch[1])

    def on_test_epoch_end(self, trainer, pl_module) -> None:
        names = pl_module.class_names
        counts = self.matrix.compute()  # summed over every rank
        per_class = counts.diagonal().float() / counts.sum(1).clamp_min(1)
        for name, acc in zip(names, per_class):
            pl_module.log(f"test/acc_{name}", acc)
        self.results = {"per_category": {n: float(a) * 100 for n, a in zip(names, per_class)},
                        "confusion": counts.tolist()}
        if trainer.is_global_zero:
            fig, _ = self.matrix.plot(val=counts, labels=names)
            fig.set_size_inches(6.5, 5.5)
            fig.set_layout_engine("tight")  # the plot comes with its own engine: say it, no warning
            publish(trainer, "test/confusion", fig,
                    Path(trainer.default_root_dir) / "figures" / "confusion.png")
        self.matrix.reset()  # on every rank, whether or not it draws

    def report(self) -> dict:
        return self.results

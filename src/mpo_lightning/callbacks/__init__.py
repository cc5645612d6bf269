"""Lightning callbacks for what the paper shows: the confusion matrix, the adaptive fusion's
gate weights, Grad-CAM maps and rotation robustness. Those that report into ``metrics.json``
subclass :class:`Reports`."""

from .averaging import WeightAverage, averaging
from .batchnorm import BatchNormWarmStart
from .confusion import ConfusionMatrix
from .gate import GateWeights
from .gradcam import GradCAM
from .previous import PreviousCheckpoint
from .progress import EpochLines
from .report import FitStart, Reports, collect_reports
from .rotation import RotationRobustness

__all__ = ["BatchNormWarmStart", "ConfusionMatrix", "EpochLines", "FitStart", "GateWeights", "GradCAM",
           "PreviousCheckpoint", "Reports", "RotationRobustness", "WeightAverage",
           "averaging", "collect_reports"]

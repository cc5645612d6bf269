"""Lightning callbacks for what the paper shows: Grad-CAM maps and rotation robustness."""

from .gradcam import GradCAM
from .rotation import RotationRobustness

__all__ = ["GradCAM", "RotationRobustness"]

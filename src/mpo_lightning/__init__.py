"""Place categorization from panoramic LiDAR scans (Nakashima et al., Advanced Robotics 2018).

The Python API (``mpo_lightning.api``, docs/api.md): ``load_model``, ``read_scan``,
``explain``, ``export``; imported on first use, so the constants below cost nothing."""

import sys
import types

__version__ = "0.1.0"

CATEGORIES = ("coast", "forest", "parking_in", "parking_out", "residential", "urban")
MODALITIES = ("depth", "reflectance", "both")
_API = ("LidarScan", "Model", "Prediction", "explain", "export", "load_model", "read_scan")


def __getattr__(name: str):
    if name in _API:
        from . import api

        return getattr(api, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class _Package(types.ModuleType):
    """``mpo.explain`` and ``mpo.export`` stay the API's functions once the commands of the
    same names (``python -m mpo_lightning.explain``, ``.export``) are imported: an import
    binds a submodule onto its package, which would hide them. The commands stay reachable
    as modules (``from mpo_lightning.export import main``, ``importlib``)."""

    def __setattr__(self, name, value):
        if name in _API and isinstance(value, types.ModuleType):
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package

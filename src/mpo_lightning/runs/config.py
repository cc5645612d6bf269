"""The train config, inside and outside the entry point: its resolvers, and Hydra's compose API
for the tools (``reproduce``, ``baselines``, ``bench``), so that the cache location, presets and
profiles come from one place (``paths.cache_dir``, ``data.*``, ``experiment=``)."""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from ..core.errors import ConfigError
from ..core.hardware import default_deterministic, default_precision

CONF = Path(__file__).resolve().parents[1] / "conf"

OmegaConf.register_new_resolver("mpo_precision", default_precision, replace=True)
OmegaConf.register_new_resolver("mpo_deterministic", default_deterministic, replace=True)
OmegaConf.register_new_resolver("mpo_subdir", lambda name: f"{name}/" if name else "", replace=True)
OmegaConf.register_new_resolver("mpo_cuda", lambda: __import__("torch").cuda.is_available(),
                                replace=True)


def compose_train(overrides: list[str] | None = None) -> DictConfig:
    """``conf/train.yaml`` with ``overrides``, as ``python -m mpo_lightning.train`` sees it; a
    bad override is a :class:`ConfigError` of one line (Hydra's message, as train prints it)."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.errors import HydraException

    try:
        if GlobalHydra.instance().is_initialized():
            return compose("train", overrides=list(overrides or []))
        with initialize_config_dir(str(CONF), version_base="1.3"):
            return compose("train", overrides=list(overrides or []))
    except HydraException as exc:
        raise ConfigError(" ".join(str(exc).split())) from None


def datamodule(cfg: DictConfig, **overrides):
    """The run's DataModule from its ``data`` config, as the entry point builds it. A problem it
    refuses (an MPOError naming its key) is raised as itself, not inside Hydra's
    InstantiationException (three lines, exit code 1)."""
    from hydra.errors import InstantiationException
    from hydra.utils import instantiate

    from ..core.errors import MPOError

    try:
        return instantiate(cfg.data, **overrides)
    except InstantiationException as exc:
        if isinstance(exc.__cause__, MPOError):
            raise exc.__cause__ from None
        raise

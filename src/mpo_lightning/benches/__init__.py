"""The benches of ``python -m mpo_lightning.bench``: each a function that measures and returns
its figures, registered with the goals it is held to and the command's options it reads."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field


@dataclass(frozen=True)
class Bench:
    name: str
    run: Callable[..., dict]
    goals: dict[str, tuple[str, float]] = field(default_factory=dict)
    options: tuple[str, ...] = ()  # the command's options it takes (ckpt, reference)


BENCHES: dict[str, Bench] = {}


def register(name: str, goals: dict[str, tuple[str, float]] | None = None, options: tuple[str, ...] = ()):
    """Register a bench under ``name``; ``goals``: figure -> (``<=``, ``>=`` or ``>``, target)."""

    def wrap(fn: Callable[..., dict]) -> Callable[..., dict]:
        BENCHES[name] = Bench(name, fn, dict(goals or {}), tuple(options))
        return fn

    return wrap


def all_benches() -> dict[str, Bench]:
    """Every bench, in the order the command runs them."""
    from . import data, deploy, training  # noqa: F401  (they register on import)

    order = ("projection", "simulator", "cache", "predict", "training", "callbacks", "figure_data",
             "fusion_sweep", "channels_last", "gist", "precision", "readers", "checksum", "onnx",
             "stream", "deploy", "peak")
    return {name: BENCHES[name] for name in order}


def goals() -> dict[str, tuple[str, float]]:
    """Every figure's goal, over all benches."""
    return {k: v for bench in all_benches().values() for k, v in bench.goals.items()}

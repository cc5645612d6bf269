"""``python -m mpo_lightning.bench [json=FILE] [only=NAME ...] [ckpt=M] [reference=R]``:
measured figures, each with its goal, references timed side by side in the same process. The
benches and their goals are :mod:`mpo_lightning.benches`; a bench that fails is recorded as
``<name>_failed`` with its reason, the others still run, and the exit is non-zero."""

from __future__ import annotations

import logging
import sys

import numpy as np

from .benches import all_benches, goals
from .core.cli import Option, parse_options, run_tool
from .core.errors import MPOError

log = logging.getLogger(__name__)
BENCHES = all_benches()
GOALS = goals()


def _machine() -> dict:
    """What the figures were measured on, written beside them (a run's ``machine``, as text)."""
    from .core.hardware import machine

    m = machine()
    return {"cpu": m["cpu"], "cpu_isa": m["isa"], "cpu_threads": str(m["threads"]),
            "torch": m["torch"], "numpy": np.__version__, "gpu": m["gpu"] or "none"}


def _print(figures: dict) -> bool:
    """One line per figure, with its goal where it has one; False if a goal was missed."""
    ok = True
    for key, value in figures.items():
        goal = GOALS.get(key)
        if isinstance(value, str) and key.endswith(("_failed", "_refused")):
            ok = False
            print(f"{key:34s} FAILED: {value}")
        elif isinstance(value, str):
            print(f"{key:34s} {value:>12s}")
        elif goal:
            op, target = goal
            met = {"<=": value <= target, ">=": value >= target, ">": value > target}[op]
            ok &= met
            print(f"{key:34s} {value:12.3f}   goal {op} {target:g}   {'ok' if met else 'MISSED'}")
        else:
            print(f"{key:34s} {value:12.3f}")
    sys.stdout.flush()
    return ok

OPTIONS = [
    Option("json", None, "write the figures here"),
    Option("only", [], "run only these benches", list, tuple(BENCHES)),
    Option("ckpt", None, "a trained checkpoint, for the precision and deploy figures"),
    Option("reference", None, "deploy: the checkpoint ckpt= would replace (same fold; the full-width "
           "fp32 model), measured beside it"),
]


def main(argv: list[str] | None = None) -> int:
    args = parse_options(sys.argv[1:] if argv is None else argv, OPTIONS, "bench", __doc__)
    results: dict = _machine()
    ok = _print(results)
    names = args.only or list(BENCHES)
    failed = {}
    for i, name in enumerate(names, 1):  # printed as each finishes: the whole set takes minutes
        print(f"# [{i}/{len(names)}] {name}", flush=True)
        bench = BENCHES[name]
        try:  # every bench the same way: the command's options it declares, by name
            figures = bench.run(**{option: getattr(args, option) for option in bench.options})
        except Exception as exc:  # one failing part loses its own figures, not the others'
            if not isinstance(exc, MPOError):
                log.exception("bench %s failed", name)
            figures = {f"{name}_failed": f"{type(exc).__name__}: {exc}"}
            failed[name] = figures[f"{name}_failed"]
        ok &= _print(figures)
        results.update(figures)
    if failed:
        print(f"failed: {', '.join(failed)} (the other figures were measured)", flush=True)
    if args.json:
        from .core.io import atomic_write_json

        atomic_write_json(args.json, {"results": results, "goals": {k: list(v) for k, v in GOALS.items()}})
    return 0 if ok else 1


def cli() -> None:
    """The console script."""
    run_tool(main)


if __name__ == "__main__":
    cli()

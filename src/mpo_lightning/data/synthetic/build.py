"""The embedded synthetic MPO, simulated straight into a cache (:mod:`..cache`)."""

from __future__ import annotations

import logging
import os
from dataclasses import asdict
from pathlib import Path

import numpy as np

from ... import CATEGORIES
from ..building import run_resumable
from ..cache import CACHE_VERSION, build_once, content_fingerprint, scan_bytes, write_cache
from ..projection import HDL32E, Sensor, to_panorama

log = logging.getLogger(__name__)


def _simulate_set(category: str, set_index: int, n: int, seed: int, sensor: Sensor,
                  randomize: dict | None = None, world: str = "embedded"):
    from .simulator import scan_setting, simulate_scan

    randomize = randomize or {}
    out = np.empty((n, 2, sensor.height, sensor.width), np.float16)
    k = int(randomize.get("areas_per_set", 1))
    # area by area (scan i is of area i mod k): each area's scene is built once, whatever k
    for i in sorted(range(n), key=lambda i: (i % k, i)):  # each scan with its own sensor, mount, roof
        scan_sensor, height, rings, intensity = scan_setting(randomize, category, set_index, i, seed, sensor)
        points = simulate_scan(category, set_index, i, seed, scan_sensor, height, rings,
                               intensity=intensity, open_streets=randomize.get("open_streets", 0.0),
                               world=world, variety=randomize.get("variety", 0.0),
                               areas_per_set=randomize.get("areas_per_set", 1))
        out[i] = to_panorama(points, scan_sensor)
    prefix = "synthetic" if world == "embedded" else world
    return out, [(category, set_index, i, f"{prefix}:{category}/{set_index}/{i}", 1)
                 for i in range(n)], {}


def synthetic_fingerprint(preset: str, seed: int = 0, sensor: Sensor = HDL32E,
                          randomize: dict | None = None, world: str = "embedded") -> str:
    """What identifies a synthetic cache's content (checkpoints record it too)."""
    from .simulator import INTENSITY_KEYS, SIM_VERSION, check_randomize, world_builders
    from .variety import VERSION as VARIETY_VERSION

    world_builders(world)  # a bad name: one error
    what = {"v": CACHE_VERSION, "sim": SIM_VERSION, "preset": preset, "seed": seed,
            "sensor": asdict(sensor)}
    if world != "embedded":  # the embedded world's fingerprint as before worlds existed
        what["world"] = world
    if randomize := check_randomize(randomize):  # off: the fingerprint of before it existed
        what["randomize"] = randomize
        if set(randomize) & set(INTENSITY_KEYS):  # intensity model 2: they leave the depth alone
            what["intensity"] = 2
        if "variety" in randomize:  # its layouts change apart from SIM_VERSION's scenes
            what["variety"] = VARIETY_VERSION
    return content_fingerprint(what)


def build_synthetic(path: Path, preset: str = "small", seed: int = 0, sensor: Sensor = HDL32E,
                    workers: int = 0, randomize: dict | None = None, world: str = "embedded") -> Path:
    """The embedded synthetic MPO (``world="heldout"``: the held-out world, never trained on),
    simulated straight into a cache (reused when current)."""
    from .simulator import check_randomize, scans_per_set

    counts = scans_per_set(preset)
    randomize = check_randomize(randomize)
    fingerprint = synthetic_fingerprint(preset, seed, sensor, randomize, world)
    path = Path(path)

    def build() -> Path:
        jobs = [(c, s, int(counts[ci, s]), seed, sensor, randomize, world)
                for ci, c in enumerate(CATEGORIES) for s in range(counts.shape[1])]
        log.info("simulating the %s world (%s, %d scans) into %s", world, preset, counts.sum(), path)
        results = run_resumable(path, fingerprint, _simulate_set, jobs, [j[2] for j in jobs],
                                scan_bytes(sensor), workers or min(os.cpu_count() or 1, 8),
                                f"synthetic MPO ({preset})" if world == "embedded"
                                else f"{world} world ({preset})")
        rows = [row for r in results for row in r[1]]
        meta = {"fingerprint": fingerprint, "kind": "synthetic", "world": world, "preset": preset,
                "seed": seed,
                "sensor": asdict(sensor), "randomize": randomize, "n": len(rows)}
        return write_cache(path, [r[0] for r in results], rows, meta)

    return build_once(path, fingerprint, build)

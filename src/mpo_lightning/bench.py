"""``python -m mpo_lightning.bench [--json FILE] [--only NAME ...]``: measured figures, each with
its goal, references timed side by side in the same process."""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

from .data.projection import HDL32E, Sensor, resize_bilinear, to_panorama


def _best_of(fn, repeat: int = 5, number: int = 20) -> float:
    """Best mean seconds per call over ``repeat`` rounds of ``number`` calls."""
    fn()
    best = math.inf
    for _ in range(repeat):
        t = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t) / number)
    return best


def project_loop(points: np.ndarray, sensor: Sensor = HDL32E, fast: bool = False) -> np.ndarray:
    """Reference: one point at a time in Python, as the textbook loop over the array's rows
    (``fast=True``: over ``tolist()`` with ``math``, the quickest pure-Python form)."""
    full = np.zeros((2, sensor.n_rings, sensor.n_columns), np.float32)
    spacing = (sensor.fov_up - sensor.fov_down) / (sensor.n_rings - 1)
    rows = points.tolist() if fast else points
    sqrt, asin, atan2, degrees = ((math.sqrt, math.asin, math.atan2, math.degrees) if fast else
                                  (np.sqrt, np.arcsin, np.arctan2, np.degrees))
    for x, y, z, i in rows:
        r = sqrt(x * x + y * y + z * z)
        if not sensor.min_range <= r < sensor.max_range:
            continue
        row = round(float((sensor.fov_up - degrees(asin(z / r))) / spacing))
        if not 0 <= row < sensor.n_rings:
            continue
        col = round(float((degrees(atan2(x, y)) - 180.0) * sensor.n_columns / 360.0)) % sensor.n_columns
        d = r / sensor.max_range
        if full[0, row, col] == 0 or d < full[0, row, col]:
            full[0, row, col] = d
            full[1, row, col] = min(i / sensor.max_intensity, 1.0)
    return resize_bilinear(full, sensor.height, sensor.width)


def project_argsort(points: np.ndarray, sensor: Sensor = HDL32E) -> np.ndarray:
    """Reference: the usual NumPy idiom (sort far-to-near, let the last write win)."""
    xyz, inten = points[:, :3], points[:, 3]
    r = np.linalg.norm(xyz, axis=1)
    keep = (r >= sensor.min_range) & (r < sensor.max_range)
    spacing = (sensor.fov_up - sensor.fov_down) / (sensor.n_rings - 1)
    row = np.rint((sensor.fov_up - np.degrees(np.arcsin(xyz[:, 2] / np.where(keep, r, 1)))) / spacing)
    col = np.rint((np.degrees(np.arctan2(xyz[:, 0], xyz[:, 1])) - 180) * sensor.n_columns / 360)
    keep &= (row >= 0) & (row < sensor.n_rings)
    row, col, r, inten = row[keep].astype(int), col[keep].astype(int) % sensor.n_columns, r[keep], inten[keep]
    order = np.argsort(-r, kind="stable")
    full = np.zeros((2, sensor.n_rings, sensor.n_columns), np.float32)
    full[0, row[order], col[order]] = r[order] / sensor.max_range
    full[1, row[order], col[order]] = np.clip(inten[order] / sensor.max_intensity, 0, 1)
    return resize_bilinear(full, sensor.height, sensor.width)


def bench_projection() -> dict:
    from .data.simulator import simulate_scan

    pts = simulate_scan("urban", 0, 0)
    extra = simulate_scan("forest", 0, 0)  # pad to the 70k points of a full HDL-32E sweep
    pts = np.concatenate([pts, extra])[:70_000]
    fast = _best_of(lambda: to_panorama(pts), 7, 50)
    ref_sort = _best_of(lambda: project_argsort(pts), 3, 10)
    ref_loop = _best_of(lambda: project_loop(pts), 1, 1)
    ref_fast_loop = _best_of(lambda: project_loop(pts, fast=True), 1, 2)
    agree = float(np.abs(to_panorama(pts) - project_loop(pts, fast=True)).max())
    return {"projection_ms_per_scan": fast * 1e3, "projection_argsort_ms": ref_sort * 1e3,
            "projection_loop_ms": ref_loop * 1e3, "projection_speedup_vs_loop": ref_loop / fast,
            "projection_speedup_vs_argsort": ref_sort / fast,
            "projection_tolist_loop_ms": ref_fast_loop * 1e3,
            "projection_max_abs_diff_vs_loop": agree, "projection_points": len(pts)}


def bench_simulator() -> dict:
    from .data.simulator import simulate_scan

    simulate_scan("residential", 0, 0)  # the area's mesh is built once per set
    n = 60
    t = time.perf_counter()
    for i in range(1, n + 1):
        to_panorama(simulate_scan("residential", 0, i))
    return {"simulator_scans_per_s": n / (time.perf_counter() - t)}


def bench_callbacks(n: int = 256) -> dict:
    """Extra test-time work of the default callbacks, full-width vgg, this machine."""
    import torch

    from .gradcam import gradcam
    from .models import create
    from .utils import default_precision

    net = create("vgg").eval()
    x = torch.rand(n, 1, 32, 384)
    y = torch.randint(0, 6, (n,))
    t = time.perf_counter()
    for i in range(0, n, 64):
        gradcam(net, x[i:i + 64], y[i:i + 64])
    cam = time.perf_counter() - t
    bf16 = default_precision() == "bf16-mixed"
    t = time.perf_counter()
    with torch.inference_mode(), torch.autocast("cpu", torch.bfloat16, enabled=bf16):
        for shift in range(0, 384, 32):  # RotationRobustness(step_deg=30): 12 distinct shifts
            for i in range(0, n, 256):
                net(torch.roll(x[i:i + 256], shift, -1))
    rot = time.perf_counter() - t
    return {"gradcam_s_per_1000_test_images": cam / n * 1000,
            "rotation_s_per_1000_test_images": rot / n * 1000}


GOALS = {
    "projection_ms_per_scan": ("<=", 1.0),
    "projection_speedup_vs_loop": (">=", 200.0),
    "simulator_scans_per_s": (">=", 50.0),
}
BENCHES = {"projection": bench_projection, "simulator": bench_simulator,
           "callbacks": bench_callbacks}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mpo_lightning.bench", description=__doc__)
    ap.add_argument("--json", help="write the figures here")
    ap.add_argument("--only", nargs="*", choices=list(BENCHES), help="run only these")
    args = ap.parse_args(argv)
    results: dict = {}
    for name in args.only or BENCHES:
        results.update(BENCHES[name]())
    ok = True
    for key, value in results.items():
        goal = GOALS.get(key)
        if goal:
            op, target = goal
            met = value <= target if op == "<=" else value >= target
            ok &= met
            print(f"{key:34s} {value:12.3f}   goal {op} {target:g}   {'ok' if met else 'MISSED'}")
        else:
            print(f"{key:34s} {value:12.3f}")
    if args.json:
        from .utils import atomic_write_json

        atomic_write_json(args.json, {"results": results, "goals": {k: list(v) for k, v in GOALS.items()}})
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

"""``python -m mpo_lightning.data.gallery [--out docs/gallery] [--tensorboard DIR] [--set K]``:
per category, a simulated scan's depth and reflectance panoramas (as in the paper's example
figure) and a 3D view of its point cloud, to PNG and to TensorBoard."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ... import CATEGORIES
from ...viz.figures import plt, save
from ..projection import to_panorama
from .simulator import simulate_scan


def category_figure(category: str, set_index: int = 0, scan_index: int = 3, seed: int = 0):
    pts = simulate_scan(category, set_index, scan_index, seed)
    pano = to_panorama(pts)
    fig = plt.figure(figsize=(12, 5.2))
    ax = fig.add_axes([0.03, 0.80, 0.94, 0.13])
    ax.imshow(pano[0], cmap="turbo", aspect="auto", vmin=0, vmax=0.4)
    ax.set_title(f"{category} (set {set_index + 1}, scan {scan_index}): depth", fontsize=9, loc="left")
    ax.axis("off")
    ax = fig.add_axes([0.03, 0.60, 0.94, 0.13])
    ax.imshow(pano[1], cmap="gray", aspect="auto", vmin=0, vmax=0.6)
    ax.set_title("reflectance", fontsize=9, loc="left")
    ax.axis("off")
    ax = fig.add_axes([0.0, -0.12, 1.0, 0.70], projection="3d")
    ax.set_facecolor((1, 1, 1, 0))
    near = np.abs(pts[:, :2]).max(axis=1) < 35
    sub = pts[near][:: max(1, near.sum() // 40000)]
    ax.scatter(sub[:, 0], sub[:, 1], sub[:, 2], c=sub[:, 2], cmap="viridis", s=0.4, vmin=-2, vmax=6,
               linewidths=0)
    ax.set_xlim(-35, 35)
    ax.set_ylim(-35, 35)
    ax.set_zlim(-2, 12)
    ax.set_box_aspect((1, 1, 0.2), zoom=1.9)
    ax.view_init(elev=28, azim=-65)
    ax.set_axis_off()
    return fig


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mpo_lightning.data.gallery", description=__doc__)
    ap.add_argument("--out", type=Path, default=Path("docs/gallery"))
    ap.add_argument("--tensorboard", type=Path, help="also write the figures as TensorBoard images")
    ap.add_argument("--set", type=int, default=0)
    ap.add_argument("--scan", type=int, default=3)
    args = ap.parse_args(argv)
    writer = None
    if args.tensorboard:
        from torch.utils.tensorboard import SummaryWriter

        writer = SummaryWriter(str(args.tensorboard))
    for c in CATEGORIES:
        fig = category_figure(c, args.set, args.scan)
        path = save(fig, args.out / f"{c}.png")
        if writer:
            writer.add_figure(f"gallery/{c}", fig)
        plt.close(fig)
        print(f"wrote {path}")
    if writer:
        writer.close()
    return 0

"""Per category, a simulated scan's depth and reflectance panoramas and a 3D view of its point
cloud (the command: ``python -m mpo_lightning.gallery``)."""

from __future__ import annotations

import numpy as np

from ...viz.figures import plt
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

"""Matplotlib figures (headless) for panoramas, Grad-CAM maps, confusion and rotation curves."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def overlay(ax, panorama: np.ndarray, cam: np.ndarray | None = None, title: str = "",
            signed: bool = False) -> None:
    """A map over its panorama: on [0, 1] (jet), or ``signed`` on [-1, 1] (red for, blue
    against)."""
    ax.imshow(panorama, cmap="gray", aspect="auto", vmin=0, vmax=max(float(panorama.max()), 1e-6))
    if cam is not None:
        ax.imshow(cam, cmap="RdBu_r" if signed else "jet", alpha=0.55 if signed else 0.45,
                  vmin=-1 if signed else 0, vmax=1, aspect="auto")
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title, fontsize=8, loc="left")


def grid(panels: list[list[tuple]], col_titles: list[str] | None = None, suptitle: str = ""):
    """``panels[row][col] = (panorama, cam or None, title[, signed])``; panoramas are 12:1
    strips."""
    rows, cols = len(panels), max(len(r) for r in panels)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 0.75 * rows + 0.6), squeeze=False)
    for r, row in enumerate(panels):
        for c in range(cols):
            ax = axes[r][c]
            if c < len(row):
                overlay(ax, *row[c])
            else:
                ax.axis("off")
    if suptitle:
        fig.suptitle(suptitle, fontsize=10)
    height = fig.get_figheight()
    # column titles go above the first row's own (left) titles: as figure text, since an
    # axes' title pad moves all three of its titles together
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.25 / height) if col_titles else None)
    for c, t in enumerate(col_titles or []):
        box = axes[0][c].get_position()
        fig.text((box.x0 + box.x1) / 2, box.y1 + 0.2 / height, t, ha="center", va="bottom",
                 fontsize=9, weight="bold")
    return fig


def strips(rows: list[list[tuple]], width: float = 12.0, row_height: float = 1.05, fontsize: int = 8):
    """Panorama images as strips: ``rows[r][c] = (title, image, cmap, vmax)``, drawn on
    [0, vmax] with no smoothing (a hole stays a hole)."""
    cols = max(len(r) for r in rows)
    fig, axes = plt.subplots(len(rows), cols, figsize=(width, row_height * len(rows) + 0.2),
                             squeeze=False)
    for row, row_axes in zip(rows, axes):
        for ax, (title, image, cmap, vmax) in zip(row_axes, row):
            ax.imshow(image, cmap=cmap, aspect="auto", vmin=0, vmax=vmax, interpolation="nearest")
            ax.set_title(title, fontsize=fontsize, loc="left")
            ax.axis("off")
    fig.tight_layout(pad=0.3)
    return fig


def save(fig, path: Path) -> Path:
    """PNG written beside and renamed into place."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp.png")
    fig.savefig(tmp, dpi=110)
    tmp.replace(path)
    return path


def rotation_curves(curves: dict[str, tuple[np.ndarray, np.ndarray]], title: str = ""):
    """Test accuracy against the horizontal rotation angle, one line per run."""
    fig, ax = plt.subplots(figsize=(6, 3.6))
    for label, (angle, acc) in curves.items():
        ax.plot(angle, acc, marker="o", ms=3, label=label)
    ax.set_xlabel("rotation [deg]")
    ax.set_ylabel("test accuracy [%]")
    ax.set_xticks(np.arange(0, 361, 45))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    if title:
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return fig


def publish(trainer, tag: str, fig, path: Path, dpi: int = 110) -> Path:
    """A run's figure as a PNG (written beside and renamed into place) and, where the run has
    a TensorBoard logger, as that logger's image ``tag``: rendered once for both (drawing
    dominates a tiny run's time), then closed."""
    from lightning.pytorch.loggers import TensorBoardLogger
    from PIL import Image

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.set_dpi(dpi)
    fig.canvas.draw()
    rgb = np.asarray(fig.canvas.buffer_rgba())[..., :3]
    plt.close(fig)
    tmp = path.with_name(f".{path.stem}.tmp.png")
    Image.fromarray(rgb).save(tmp, format="png")
    tmp.replace(path)
    for lg in trainer.loggers:
        if isinstance(lg, TensorBoardLogger):
            lg.experiment.add_image(tag, rgb, global_step=trainer.global_step, dataformats="HWC")
    return path

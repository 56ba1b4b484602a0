"""One Ouster frame as a picture: the destaggered range image and a top view of its points."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only: the refiner runs headless
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hisc4d.io.ouster.frames import LidarFrame  # noqa: E402
from hisc4d.io.ouster.metadata import SensorInfo  # noqa: E402


def destagger(image: np.ndarray, shifts: np.ndarray) -> np.ndarray:
    """Rows shifted by pixel_shift_by_row so that a column is one azimuth (for images only)."""
    out = np.empty_like(image)
    for r, s in enumerate(shifts):
        out[r] = np.roll(image[r], int(s))
    return out


def plot_frame(info: SensorInfo, frame: LidarFrame, xyz: np.ndarray, path: Path, title: str) -> None:
    fig = plt.figure(figsize=(12, 8), constrained_layout=True)
    grid = fig.add_gridspec(2, 2, height_ratios=[1, 2])
    ax = fig.add_subplot(grid[0, :])
    img = destagger(frame.range.astype(np.float64) / 1000.0, info.pixel_shift_by_row)
    valid = img[img > 0]
    vmax = np.percentile(valid, 98) if valid.size else 1.0
    shown = ax.imshow(np.where(img > 0, img, np.nan), aspect="auto", cmap="viridis", interpolation="nearest",
                      vmin=0, vmax=vmax)
    fig.colorbar(shown, ax=ax, label="range (m)")
    ax.set_title(f"{title}: frame {frame.frame_id}, {'complete' if frame.complete else 'partial'}, "
                 f"{frame.valid_columns}/{info.columns_per_frame} columns (no return: white)")
    ax.set_xlabel("column (destaggered)")
    ax.set_ylabel("beam")
    pts = xyz.reshape(-1, 3)
    pts = pts[np.any(pts != 0, axis=1)]
    lim = np.percentile(np.abs(pts), 98) * 1.1 if len(pts) else 1.0
    for col, (i, j, name) in enumerate(((0, 1, "top view (x, y)"), (0, 2, "side view (x, z)"))):
        view = fig.add_subplot(grid[1, col])
        if len(pts):
            order = np.argsort(pts[:, 2] if j == 1 else pts[:, 1])
            view.scatter(pts[order, i], pts[order, j], c=pts[order, 2], s=0.3, cmap="turbo", linewidths=0,
                         vmin=np.percentile(pts[:, 2], 2), vmax=np.percentile(pts[:, 2], 98))
            view.set_xlim(-lim, lim)
            view.set_ylim(-lim, lim)
        view.set_aspect("equal")
        view.set_xlabel("x (m, sensor frame)")
        view.set_ylabel("y (m)" if j == 1 else "z (m)")
        view.set_title(f"{name}, {len(pts):,} points coloured by z")
    fig.savefig(path, dpi=100)
    plt.close(fig)

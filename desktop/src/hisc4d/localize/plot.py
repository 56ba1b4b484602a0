"""Top view of the first person's pelvis: Baseline 1 (IMU only), Baseline 2 (LiDAR localisation) and the LiDAR."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hisc4d.metrics.results import PersonResult


def pelvis_positions(r: PersonResult, pelvis_rest: np.ndarray) -> np.ndarray:
    return r.trans + pelvis_rest  # SMPL's posed pelvis joint is its rest joint plus the translation


def plot_top_view(baseline1: PersonResult, baseline2: PersonResult, lidar: np.ndarray, valid: np.ndarray,
                  pelvis_rest: np.ndarray, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 8))
    p1, p2 = pelvis_positions(baseline1, pelvis_rest), pelvis_positions(baseline2, pelvis_rest)
    ax.plot(p1[valid, 0], p1[valid, 1], color="tab:red", lw=1.2, label="Baseline 1 (IMU only) pelvis")
    ax.plot(p2[valid, 0], p2[valid, 1], color="tab:blue", lw=1.2, label="Baseline 2 (IMU + LiDAR) pelvis")
    ax.plot(lidar[valid, 0], lidar[valid, 1], "k--", lw=0.8, label="LiDAR trajectory", zorder=3)
    for p, c in ((p1, "tab:red"), (p2, "tab:blue")):
        q = p[valid]
        ax.plot(*q[0, :2], "o", color=c, ms=6)
        ax.plot(*q[-1, :2], "s", color=c, ms=6, mfc="none")
    ax.set_aspect("equal")
    ax.set_xlabel("W x (m, the wearer's right at the start)")
    ax.set_ylabel("W y (m, front)")
    ax.set_title("First person, top view (circle: start, square: end)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path

"""Top view of the trajectory before and after loop closure, with the loop edges."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hisc4d.slam.loop_closure import Loop
from hisc4d.slam.trajectory import Trajectory


def plot_top_view(path: str | Path, odom: Trajectory, slam: Trajectory, key_positions: np.ndarray,
                  loops: list[Loop], title: str, map_points: np.ndarray | None = None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 8))
    if map_points is not None and len(map_points):
        # The map as a density image: quick for millions of points.
        cell = 0.1
        lo, hi = map_points[:, :2].min(0), map_points[:, :2].max(0) + cell
        bins = np.maximum(((hi - lo) / cell).astype(int), 1)
        h, _, _ = np.histogram2d(map_points[:, 0], map_points[:, 1], bins=bins, range=[[lo[0], hi[0]], [lo[1], hi[1]]])
        ax.imshow(np.log1p(h.T), origin="lower", extent=[lo[0], hi[0], lo[1], hi[1]], cmap="Greys",
                  vmax=np.log1p(h).max() * 1.5, interpolation="nearest")
    ax.plot(odom.positions[:, 0], odom.positions[:, 1], color="tab:red", lw=1.0, label="odometry (before)")
    ax.plot(slam.positions[:, 0], slam.positions[:, 1], color="tab:blue", lw=1.2, label="after loop closure")
    styles = {"loop edge": dict(color="tab:green", lw=1.0),
              "verified, inconsistent (left out)": dict(color="tab:orange", lw=1.0, ls="--"),
              "rejected candidate": dict(color="0.5", lw=0.6, ls=":")}
    for lp in loops:
        kind = ("loop edge" if lp.in_graph or (lp.in_graph is None and lp.accepted) else
                "verified, inconsistent (left out)" if lp.accepted else "rejected candidate")
        a, b = key_positions[lp.query], key_positions[lp.match]
        ax.plot([a[0], b[0]], [a[1], b[1]], **styles[kind], label=kind)
    ax.plot(*slam.positions[0, :2], "ko", ms=5, label="start")
    ax.plot(*slam.positions[-1, :2], "ks", ms=5, mfc="none", label="end")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    kept = sum(bool(lp.in_graph) for lp in loops)
    ax.set_title(f"{title}: {kept} loop edges ({sum(lp.accepted for lp in loops)} verified) of {len(loops)} "
                 "candidates")
    handles, labels = ax.get_legend_handles_labels()
    seen = {}
    for h, lab in zip(handles, labels):
        seen.setdefault(lab, h)
    ax.legend(seen.values(), seen.keys(), loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)

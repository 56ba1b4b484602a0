"""The sync figure: LiDAR height and each performer's matched height (the wearer's skeleton's LiDAR point, the
second person's hips) on the LiDAR clock with the detected jumps, and each matched jump close up with its samples,
the fitted gravity parabolas and the time the jump shapes' alignment gave."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hisc4d.capture.folder import Capture
from hisc4d.sync.jumps import Apex
from hisc4d.sync.pipeline import SyncResult

COLOURS = {"lidar": "tab:blue", "wearer": "tab:orange", "second": "tab:green"}


def _parabola(ax, a: Apex, shift_s: float, level: float, colour: str, clock=None) -> None:
    t = np.linspace(a.fit_times_s[0], a.fit_times_s[-1], 50) if len(a.fit_times_s) else np.array([a.time_s])
    h = a.height_m - 4.903325 * (t - a.time_s) ** 2
    tl = clock.to_lidar(t) if clock else t
    ax.plot(tl - shift_s, h - level, "-", color=colour, lw=1.5, alpha=0.8)
    ft = clock.to_lidar(a.fit_times_s) if clock else a.fit_times_s
    ax.plot(ft - shift_s, a.fit_heights_m - level, "o", color=colour, ms=3)


def plot_sync(result: SyncResult, capture: Capture, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    start = float(result.lidar_times_s[0])
    wearer_pairs = result.performers["wearer"].pairs
    n_zoom = max(1, len(wearer_pairs))
    fig = plt.figure(figsize=(12, 7))
    grid = fig.add_gridspec(2, n_zoom, height_ratios=[1.3, 1])
    top = fig.add_subplot(grid[0, :])
    lidar_level = float(np.median(result.lidar_heights_m[: max(5, len(result.lidar_heights_m) // 50)]))
    top.plot(result.lidar_times_s - start, result.lidar_heights_m - lidar_level, color=COLOURS["lidar"], lw=1,
             label="LiDAR height")
    levels = {}
    for role, ps in result.performers.items():
        m = capture.performers[role]
        h = ps.heights_m if ps.heights_m is not None else m.hips_height_m()
        levels[role] = float(np.median(h[: max(5, len(h) // 50)]))
        top.plot(ps.clock.to_lidar(m.mocap_time_s) - start, h - levels[role], color=COLOURS[role], lw=0.8,
                 label=f"{role} {ps.point} ({ps.clock.method})")
        for a in ps.apexes:
            top.axvline(ps.clock.to_lidar(a.time_s) - start, color=COLOURS[role], ls=":", lw=0.8)
    for a in result.lidar_apexes:
        top.plot(a.time_s - start, a.height_m - lidar_level, "v", color=COLOURS["lidar"], ms=7)
    top.set_xlabel(f"LiDAR time - {start:.3f} s")
    top.set_ylabel("height over standing (m)")
    top.legend(loc="upper center", fontsize=8, ncol=3)
    top.set_title("sync jumps: LiDAR trajectory height and the suits' heights on the LiDAR clock")
    wearer = result.performers["wearer"]
    clock = wearer.clock
    wearer_h = wearer.heights_m if wearer.heights_m is not None else capture.performers["wearer"].hips_height_m()
    for k, (la, ma) in enumerate(wearer_pairs):
        ax = fig.add_subplot(grid[1, k])
        t0 = la.time_s
        near = np.abs(result.lidar_times_s - t0) < 0.6
        ax.plot(result.lidar_times_s[near] - t0, result.lidar_heights_m[near] - lidar_level, ".", color="grey",
                ms=3)
        _parabola(ax, la, t0, lidar_level, COLOURS["lidar"])
        m = capture.performers["wearer"]
        tl = clock.to_lidar(m.mocap_time_s)
        near = np.abs(tl - t0) < 0.6
        ax.plot(tl[near] - t0, wearer_h[near] - levels["wearer"], ".", color="lightgrey", ms=2)
        _parabola(ax, ma, t0, levels["wearer"], COLOURS["wearer"], clock)
        ax.axvline(0.0, color=COLOURS["lidar"], lw=0.8)
        ax.axvline(clock.to_lidar(ma.time_s) - t0, color=COLOURS["wearer"], lw=0.8, ls="--")
        if k < len(wearer.alignments) and wearer.alignments[k].aligned:
            ax.axvline(wearer.alignments[k].lidar_time_s - t0, color="black", lw=0.8, ls=":")
        ax.set_title(f"jump {k + 1}: apex {la.time_s - start:.3f} s", fontsize=9)
        ax.set_xlabel("s from the LiDAR apex")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path

"""Sub-frame time of a matched jump by aligning its whole shape: the suit's 100 Hz height of the point where the
LiDAR sits, shifted in time until it best explains the LiDAR's 20 Hz heights around the jump.

Why not the two parabolas' apexes alone: a head in a jump is not a ballistic point (the neck and knees flex in the
air), so a gravity parabola fitted to the five 20 Hz LiDAR samples near the top and one fitted to the twenty 100 Hz
suit samples there are biased differently, by up to 5 ms on the simulator's jumps. Both streams see the same head,
so the suit's signal, interpolated, is a template for the LiDAR's samples with no model of the jump at all."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar


@dataclass(frozen=True)
class JumpAlignment:
    lidar_time_s: float  # the LiDAR time at which the suit's apex sample time falls
    mocap_time_s: float  # the suit's apex time the alignment is anchored on
    rms_m: float         # height residual of the LiDAR samples against the shifted template
    samples: int         # LiDAR samples used
    aligned: bool        # False: too few usable samples, the apexes' time is kept


def _usable(lidar_t: np.ndarray, mocap_t: np.ndarray, shift_s: float, search_s: float, max_gap_s: float):
    """LiDAR samples whose mapped suit time lies, for every shift searched, between two suit frames at most
    max_gap_s apart (a burst of dropped frames bridged by a straight line is no template)."""
    m = lidar_t - shift_s
    inside = (m - search_s >= mocap_t[0]) & (m + search_s <= mocap_t[-1])
    gaps = np.flatnonzero(np.diff(mocap_t) > max_gap_s)
    for g in gaps:
        inside &= ~((m + search_s > mocap_t[g]) & (m - search_s < mocap_t[g + 1]))
    return inside


def align_jump(lidar_t, lidar_h, mocap_t, mocap_h, lidar_apex_s: float, mocap_apex_s: float,
               half_window_s: float = 0.3, search_s: float = 0.04, max_gap_s: float = 0.025,
               min_samples: int = 5) -> JumpAlignment:
    """The LiDAR time l of the suit's time mocap_apex_s: the least squares over (l, c) of
    sum_i (h_L(t_i) - h_M(mocap_apex_s + t_i - l) - c)^2 over the LiDAR samples within half_window_s of the LiDAR
    apex, h_M the suit's height interpolated linearly, c the constant height between the two frames. l is searched
    within search_s of the apex pairing (a 1 ms grid, then a bounded scalar minimisation); over one jump the clocks'
    rate difference (< 300 ppm) moves a sample by < 0.2 ms and is left out."""
    lt = np.asarray(lidar_t, np.float64)
    lh = np.asarray(lidar_h, np.float64)
    mt = np.asarray(mocap_t, np.float64)
    mh = np.asarray(mocap_h, np.float64)
    near = np.abs(lt - lidar_apex_s) <= half_window_s
    ti, hi = lt[near], lh[near]
    shift0 = lidar_apex_s - mocap_apex_s  # lidar time - suit time under the apexes' pairing
    ok = _usable(ti, mt, shift0, search_s, max_gap_s) & np.isfinite(hi)
    ti, hi = ti[ok], hi[ok]
    if ti.size < min_samples:
        return JumpAlignment(lidar_apex_s, mocap_apex_s, float("nan"), int(ti.size), False)

    def cost(lidar_s: float) -> float:
        r = hi - np.interp(mocap_apex_s + (ti - lidar_s), mt, mh)
        r = r - r.mean()
        return float(r @ r)

    grid = lidar_apex_s + np.arange(-search_s, search_s + 5e-4, 1e-3)
    best = grid[int(np.argmin([cost(g) for g in grid]))]
    lo, hi_ = max(best - 1.5e-3, grid[0]), min(best + 1.5e-3, grid[-1])
    res = minimize_scalar(cost, bounds=(lo, hi_), method="bounded", options={"xatol": 1e-6})
    return JumpAlignment(float(res.x), mocap_apex_s, float(np.sqrt(res.fun / ti.size)), int(ti.size), True)

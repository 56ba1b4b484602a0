"""Sync jumps in a height signal (paper Sec. 4.2): peaks found on a uniform grid, each apex refined to sub-sample
time by a least-squares parabola with gravity fixed, h(t) = h0 - g/2 (t - tp)^2, over the flight samples."""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.signal import find_peaks

GRAVITY = 9.80665  # m/s^2


@dataclass(frozen=True)
class JumpParams:
    """What counts as a sync jump; every value can be overridden from the sync config."""
    min_prominence_m: float = 0.15   # against the lowest height within `window_s` around the peak
    window_s: float = 2.0            # the prominence is measured inside this window, so stairs are no jumps
    max_width_s: float = 0.8         # width at half prominence: a jump is short, a storey is long
    min_separation_s: float = 0.4   # the sync jumps may be a train of hops 0.7 s apart
    flight_drop_m: float = 0.10      # samples within this much below the peak sample enter the parabola fit
    min_flight_samples: int = 3
    grid_hz: float = 100.0           # heights are put on this uniform grid for the peak search
    gravity: float = GRAVITY


@dataclass(frozen=True)
class Apex:
    time_s: float       # fitted apex time on the signal's clock (the peak sample's time when not fitted)
    height_m: float     # fitted apex height
    prominence_m: float
    stderr_s: float     # standard error of the fitted time; -1 when not fitted
    sample_time_s: float
    fit_times_s: np.ndarray
    fit_heights_m: np.ndarray

    @property
    def fitted(self) -> bool:
        return self.stderr_s >= 0


def fit_apex(times: np.ndarray, heights: np.ndarray, gravity: float = GRAVITY) -> tuple[float, float, float]:
    """Least squares of h_i = h0 - g/2 (t_i - tp)^2 over (tp, h0) with g fixed. Moving the known term to the left,
    y_i = h_i + g/2 t_i^2 = (h0 - g/2 tp^2) + g tp t_i is a straight line in t_i, so the fit is closed-form:
    tp = slope / g, h0 = intercept + g/2 tp^2. Returns (tp, h0, standard error of tp)."""
    t = np.asarray(times, np.float64)
    h = np.asarray(heights, np.float64)
    if t.size < 2:
        raise ValueError("an apex fit needs at least two samples")
    t0 = t.mean()  # centred times keep the normal equations well conditioned (sensor clocks count from 1e3 s)
    u = t - t0
    y = h + 0.5 * gravity * u ** 2
    design = np.column_stack([np.ones_like(u), u])
    coef, *_ = np.linalg.lstsq(design, y, rcond=None)
    c, d = coef
    tp_u = d / gravity
    h0 = c + 0.5 * gravity * tp_u ** 2
    dof = t.size - 2
    if dof > 0:
        resid = y - design @ coef
        s2 = float(resid @ resid) / dof
        cov = s2 * np.linalg.inv(design.T @ design)
        stderr = float(np.sqrt(cov[1, 1])) / gravity
    else:
        stderr = 0.0
    return float(t0 + tp_u), float(h0), stderr


def _uniform(times: np.ndarray, heights: np.ndarray, hz: float) -> tuple[np.ndarray, np.ndarray]:
    """Heights on a uniform grid (gaps, e.g. dropped frames, bridged linearly), so peak widths are in seconds."""
    grid = np.arange(times[0], times[-1] + 0.5 / hz, 1.0 / hz)
    return grid, np.interp(grid, times, heights)


def find_apexes(times: np.ndarray, heights: np.ndarray, params: JumpParams = JumpParams()) -> list[Apex]:
    """Every jump of the signal in time order, each apex fitted over its own samples (not the grid's)."""
    times = np.asarray(times, np.float64)
    heights = np.asarray(heights, np.float64)
    ok = np.isfinite(times) & np.isfinite(heights)
    times, heights = times[ok], heights[ok]
    order = np.argsort(times, kind="stable")
    times, heights = times[order], heights[order]
    if times.size < 5:
        return []
    grid, h = _uniform(times, heights, params.grid_hz)
    hz = params.grid_hz
    with warnings.catch_warnings():  # flat stretches are peaks of prominence 0, which the threshold drops anyway
        warnings.filterwarnings("ignore", message="some peaks have a (prominence|width) of 0")
        peaks, props = find_peaks(h, prominence=params.min_prominence_m, wlen=max(3, int(params.window_s * hz)),
                                  width=(None, params.max_width_s * hz),
                                  distance=max(1, int(params.min_separation_s * hz)))
    out = []
    for p, prom in zip(peaks, props["prominences"]):
        # the highest real sample near the grid peak, then its contiguous run of flight samples
        near = np.flatnonzero(np.abs(times - grid[p]) <= 0.5 * params.max_width_s)
        if near.size == 0:
            continue
        k = near[np.argmax(heights[near])]
        top = heights[k]
        lo = k
        while lo > 0 and heights[lo - 1] >= top - params.flight_drop_m:
            lo -= 1
        hi = k
        while hi < times.size - 1 and heights[hi + 1] >= top - params.flight_drop_m:
            hi += 1
        ft, fh = times[lo:hi + 1], heights[lo:hi + 1]
        if ft.size >= params.min_flight_samples:
            tp, h0, se = fit_apex(ft, fh, params.gravity)
            if not ft[0] <= tp <= ft[-1]:  # a fit that leaves its own samples is not an apex
                tp, h0, se = float(times[k]), float(top), -1.0
        else:
            tp, h0, se = float(times[k]), float(top), -1.0
        out.append(Apex(tp, h0, float(prom), se, float(times[k]), ft, fh))
    return out

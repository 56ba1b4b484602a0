"""Which candidate is the second person in each frame, and where it is between detections.

Paper Sec. 3.1: "the closest box to the updated IMU translation". The IMU's pelvis track has the right motion from
frame to frame but drifts and starts anywhere; the tracker keeps an offset from it to the detections. In frame i
the prediction is imu_i + offset (the offset of the last frame where the person was found); the nearest box within
the gate is taken and the offset renewed from it. Afterwards the offsets of the accepted frames are smoothed and
interpolated across the gaps, so that between detections the person moves as its suit says.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d, median_filter

from hisc4d.track.detector import Box


@dataclass
class TrackParams:
    gate_m: float = 0.8             # a box farther than this (horizontally) from the prediction is someone else
    init_frames: int = 40           # candidates of the first frames with any are tried as the start
    init_horizon_frames: int = 100  # a start is scored by how the IMU's motion from it meets later boxes
    init_gate_m: float = 0.4        # ... within this (the suit drifts little over the horizon)
    smooth_s: float = 0.5           # Gaussian sigma of the offset's smoothing
    median_frames: int = 5          # median filter against single wrong boxes first


@dataclass
class Track:
    accepted: np.ndarray   # (F,) a box was taken in this frame
    box_xy: np.ndarray     # (F, 2) its centre (NaN elsewhere)
    offset_xy: np.ndarray  # (F, 2) smoothed, gap-filled offset from the IMU's pelvis
    position_xy: np.ndarray  # (F, 2) imu + offset: the person's horizontal position in every frame
    start_frame: int


def _follow(boxes: list[list[Box]], imu_xy: np.ndarray, start: int, start_xy: np.ndarray,
            gate: float) -> tuple[np.ndarray, np.ndarray]:
    """Forward from `start` (and backward to frame 0) with the offset renewed at every accepted box."""
    accepted = np.zeros(len(boxes), bool)
    xy = np.full((len(boxes), 2), np.nan)
    for frames in (range(start, len(boxes)), range(start - 1, -1, -1)):
        offset = start_xy - imu_xy[start]
        for i in frames:
            if not boxes[i]:
                continue
            centres = np.array([b.center[:2] for b in boxes[i]])
            d = np.linalg.norm(centres - (imu_xy[i] + offset), axis=1)
            k = int(np.argmin(d))
            if d[k] <= gate:
                accepted[i], xy[i] = True, centres[k]
                offset = centres[k] - imu_xy[i]
    return accepted, xy


def _carried_hits(boxes: list[list[Box]], imu_xy: np.ndarray, start: int, start_xy: np.ndarray, gate: float,
                  horizon: int) -> int:
    """Later frames with a box within `gate` of where the IMU's motion alone carries the start (the offset never
    renewed: anyone else moving in a way of its own drifts out of the gate)."""
    offset = start_xy - imu_xy[start]
    hits = 0
    for i in range(start + 1, min(start + horizon, len(boxes))):
        if boxes[i]:
            centres = np.array([b.center[:2] for b in boxes[i]])
            hits += bool(np.linalg.norm(centres - (imu_xy[i] + offset), axis=1).min() <= gate)
    return hits


def choose_start(boxes: list[list[Box]], imu_xy: np.ndarray, p: TrackParams) -> tuple[int, np.ndarray]:
    """The candidate of the first frames that the IMU's motion carries onto the most later boxes."""
    best = (-1, 0, None)
    tried = 0
    for i, frame in enumerate(boxes):
        if not frame:
            continue
        for b in frame:
            hits = _carried_hits(boxes, imu_xy, i, b.center[:2], p.init_gate_m, p.init_horizon_frames)
            if hits > best[0]:
                best = (hits, i, b.center[:2].copy())
        tried += 1
        if tried >= p.init_frames:
            break
    if best[2] is None:
        raise ValueError("no person-sized candidate in any frame")
    return best[1], best[2]


def track(boxes: list[list[Box]], imu_xy: np.ndarray, rate_hz: float, p: TrackParams = TrackParams()) -> Track:
    """boxes: per frame the detector's candidates; imu_xy (F, 2) the suit's pelvis in W (any origin)."""
    start, start_xy = choose_start(boxes, imu_xy, p)
    accepted, xy = _follow(boxes, imu_xy, start, start_xy, p.gate_m)
    f = np.flatnonzero(accepted)
    raw = xy[f] - imu_xy[f]
    if len(f) >= p.median_frames:
        raw = median_filter(raw, size=(p.median_frames, 1), mode="nearest")
    frames = np.arange(len(boxes))
    offset = np.column_stack([np.interp(frames, f, raw[:, k]) for k in range(2)])
    offset = gaussian_filter1d(offset, p.smooth_s * rate_hz, axis=0, mode="nearest")
    return Track(accepted, xy, offset, imu_xy + offset, start)

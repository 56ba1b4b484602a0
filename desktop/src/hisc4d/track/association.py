"""Which candidate is the second person in each frame, and where it is between detections.

Paper Sec. 3.1: "the closest box to the updated IMU translation". The IMU's pelvis track has the right motion from
frame to frame but drifts and starts anywhere; the tracker keeps an offset from it to the detections. Boxes on the
wearer's own body are dropped, and so are boxes the suit's motion does not carry onto boxes of other frames nearby
(single false detections). The start is the box the suit's motion explains best while the suit moves (a static box
fits a standing suit as well as the person does). In frame i the prediction is imu_i + offset (the offset of the
last frame where the person was found); the nearest box within the gate is taken and the offset renewed from it.
Afterwards the offsets of the accepted frames are smoothed and interpolated across the gaps, so that between
detections the person moves as its suit says.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d, median_filter

from hisc4d.track.detector import Box


@dataclass
class TrackParams:
    gate_m: float = 0.8             # a box farther than this (horizontally) from the prediction is someone else
    init_horizon_frames: int = 100  # a start is scored by how the IMU's motion from it meets the boxes this near
    init_gate_m: float = 0.4        # ... within this (the suit drifts little over the horizon)
    init_motion_m: float = 0.8      # ... counting the frames where the suit has moved this far (twice the gate)
    wearer_radius_m: float = 0.45   # a box centred this near the wearer's pelvis is the wearer's body
    confirm_frames: int = 20        # a box is a candidate once the suit's motion carries it, within init_gate_m,
    confirm_hits: int = 2           # ... onto boxes of this many other frames this near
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


def _flat(boxes: list[list[Box]]) -> tuple[np.ndarray, np.ndarray]:
    """Every box's frame (B,) and horizontal centre (B, 2), in frame order."""
    frame = np.array([i for i, f in enumerate(boxes) for _ in f], np.int64)
    xy = np.array([b.center[:2] for f in boxes for b in f], np.float64).reshape(-1, 2)
    return frame, xy


def carried_hits(frame: np.ndarray, xy: np.ndarray, imu_xy: np.ndarray, start: int, start_xy: np.ndarray,
                 horizon: int, gate: float, motion: float = 0.0) -> tuple[int, int]:
    """How the suit's motion alone (the offset never renewed) carries a start onto boxes (flat: frame (B,), centre
    (B, 2)) within `gate`, over `horizon` frames either side: (frames hit where the suit is at least `motion` from
    where it was at the start, all frames hit). Only the first count tells a person from the scene: a static box
    is hit wherever the suit stands still, never once it has moved more than the gate."""
    lo, hi = np.searchsorted(frame, [start - horizon, start + horizon + 1])
    f, c = frame[lo:hi], xy[lo:hi]
    other = f != start
    f, c = f[other], c[other]
    hit = np.linalg.norm(c - (imu_xy[f] + start_xy - imu_xy[start]), axis=1) <= gate
    moved = np.linalg.norm(imu_xy[f] - imu_xy[start], axis=1) >= motion
    return len(np.unique(f[hit & moved])), len(np.unique(f[hit]))


def confirmed_boxes(boxes: list[list[Box]], imu_xy: np.ndarray, p: TrackParams) -> list[list[Box]]:
    """The boxes that the suit's motion carries onto boxes of at least `confirm_hits` other frames within
    `confirm_frames`: a person is seen again within a second, a single false detection is not."""
    frame, xy = _flat(boxes)
    out, k = [], 0
    for i, f in enumerate(boxes):
        keep = []
        for b in f:
            hits = carried_hits(frame, xy, imu_xy, i, xy[k], p.confirm_frames, p.init_gate_m)[1]
            if hits >= p.confirm_hits:
                keep.append(b)
            k += 1
        out.append(keep)
    return out


def choose_start(boxes: list[list[Box]], imu_xy: np.ndarray, p: TrackParams) -> tuple[int, np.ndarray]:
    """The box, of any frame, that the suit's motion carries onto the most later and earlier boxes while the suit
    moves (then onto the most boxes at all: a capture where the person never moves)."""
    frame, xy = _flat(boxes)
    if len(frame) == 0:
        raise ValueError("no person-sized candidate in any frame")
    best, best_k = (-1, -1), 0
    for k in range(len(frame)):
        score = carried_hits(frame, xy, imu_xy, int(frame[k]), xy[k], p.init_horizon_frames, p.init_gate_m,
                             p.init_motion_m)
        if score > best:
            best, best_k = score, k
    return int(frame[best_k]), xy[best_k].copy()


def drop_wearer_boxes(boxes: list[list[Box]], wearer_xy: np.ndarray, radius_m: float) -> list[list[Box]]:
    """The boxes whose centre lies within `radius_m` (horizontally) of the wearer's pelvis (F, 2): the wearer's own
    body, which no second person can overlap. Frames where the wearer's position is unknown (NaN) keep theirs."""
    out = []
    for frame, w in zip(boxes, wearer_xy):
        out.append([b for b in frame if not np.linalg.norm(b.center[:2] - w) < radius_m])
    return out


def track(boxes: list[list[Box]], imu_xy: np.ndarray, rate_hz: float, p: TrackParams = TrackParams(),
          wearer_xy: np.ndarray | None = None) -> Track:
    """boxes: per frame the detector's candidates; imu_xy (F, 2) the suit's pelvis in W (any origin); wearer_xy
    (F, 2) the wearer's pelvis in W (its LiDAR localisation), whose boxes are never taken."""
    if wearer_xy is not None:
        boxes = drop_wearer_boxes(boxes, wearer_xy, p.wearer_radius_m)
    boxes = confirmed_boxes(boxes, imu_xy, p)
    start, start_xy = choose_start(boxes, imu_xy, p)
    accepted, xy = _follow(boxes, imu_xy, start, start_xy, p.gate_m)
    offset = gap_filled_offset(accepted, xy, imu_xy, rate_hz, p)
    return Track(accepted, xy, offset, imu_xy + offset, start)


def gap_filled_offset(found: np.ndarray, xy: np.ndarray, imu_xy: np.ndarray, rate_hz: float,
                      p: TrackParams = TrackParams()) -> np.ndarray:
    """(F, 2) the offset from the suit's pelvis (F, 2) to the positions xy (F, 2) of the frames where the person was
    found (F,): median-filtered against single wrong ones, interpolated across the others, smoothed."""
    f = np.flatnonzero(found)
    raw = xy[f] - imu_xy[f]
    if len(f) >= p.median_frames:
        raw = median_filter(raw, size=(p.median_frames, 1), mode="nearest")
    frames = np.arange(len(imu_xy))
    offset = np.column_stack([np.interp(frames, f, raw[:, k]) for k in range(2)])
    return gaussian_filter1d(offset, p.smooth_s * rate_hz, axis=0, mode="nearest")

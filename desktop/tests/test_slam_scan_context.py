"""Scan Context: a turned scan is the same place at a column shift that gives the turn; other places are far; loop
candidates skip the recent past."""

from __future__ import annotations

import numpy as np
import pytest

from hisc4d.slam.scan_context import ScanContextParams, descriptor, distance, loop_candidates, ring_key


def room(rng: np.random.Generator, size=(12.0, 8.0), pillars=6, n=40_000) -> np.ndarray:
    """Points on the walls, floor and a few pillars of a box room, centred near the sensor (levelled frame)."""
    w, d = size
    pts = []
    for _ in range(n // 4):
        side = rng.integers(4)
        u, z = rng.uniform(-0.5, 0.5), rng.uniform(-1.7, 1.3)
        pts.append([(u * w, -d / 2, z), (u * w, d / 2, z), (-w / 2, u * d, z), (w / 2, u * d, z)][side])
    floor = np.column_stack([rng.uniform(-w / 2, w / 2, n // 4), rng.uniform(-d / 2, d / 2, n // 4),
                             np.full(n // 4, -1.7)])
    centres = rng.uniform([-w / 2 + 1, -d / 2 + 1], [w / 2 - 1, d / 2 - 1], (pillars, 2))
    heights = rng.uniform(0.0, 1.3, pillars)
    cyl = []
    for c, h in zip(centres, heights):
        a = rng.uniform(0, 2 * np.pi, 800)
        cyl.append(np.column_stack([c[0] + 0.3 * np.cos(a), c[1] + 0.3 * np.sin(a), rng.uniform(-1.7, h, 800)]))
    return np.vstack([np.array(pts), floor, *cyl])


def yawed(points: np.ndarray, yaw: float, shift=(0.0, 0.0)) -> np.ndarray:
    """The same points seen from a sensor turned by `yaw` (and moved by `shift`)."""
    c, s = np.cos(-yaw), np.sin(-yaw)
    p = points.copy()
    p[:, :2] -= shift
    return np.column_stack([c * p[:, 0] - s * p[:, 1], s * p[:, 0] + c * p[:, 1], p[:, 2]])


@pytest.mark.parametrize("yaw_deg", [0.0, 42.0, -96.0, 180.0])
def test_turned_scan_matches_at_the_shift_of_the_turn(yaw_deg):
    pts = room(np.random.default_rng(1))
    p = ScanContextParams()
    a = descriptor(pts, p)
    b = descriptor(yawed(pts, np.radians(yaw_deg)), p)
    d, k = distance(b, a)
    assert d < 0.08
    sector = 360.0 / p.sectors
    got = (k * sector + 180.0) % 360.0 - 180.0
    want = (yaw_deg + 180.0) % 360.0 - 180.0
    assert abs((got - want + 180.0) % 360.0 - 180.0) <= sector
    assert np.allclose(ring_key(a), ring_key(b), atol=0.1)


def test_another_room_is_far_and_a_small_step_is_near():
    rng = np.random.default_rng(2)
    here = room(rng)
    other = room(np.random.default_rng(7), size=(20.0, 5.0), pillars=2)
    p = ScanContextParams()
    near, _ = distance(descriptor(yawed(here, 0.3, (0.2, -0.1)), p), descriptor(here, p))
    far, _ = distance(descriptor(other, p), descriptor(here, p))
    assert near < 0.2 < far


def test_bins_hold_the_highest_point_and_empty_bins_zero():
    p = ScanContextParams(rings=2, sectors=4, max_radius_m=10.0, height_offset_m=2.0)
    pts = np.array([[1.0, 0.1, -1.0], [1.5, 0.2, 0.5], [-7.0, 0.1, 0.0], [0.0, -3.0, -5.0]])
    d = descriptor(pts, p)
    assert d[0, 0] == pytest.approx(2.5)  # max of heights 1.0 and 2.5 in ring 0, sector 0
    assert d[1, 1] == pytest.approx(2.0)  # (-7, 0.1): ring 1, azimuth 179 degrees
    assert d[0, 3] == 0.0  # 5 m below the sensor: lifted to 0, like an empty bin
    assert np.count_nonzero(d) == 2


def test_candidates_join_revisits_and_skip_the_recent_past():
    rngs = [np.random.default_rng(s) for s in (11, 12, 13)]
    rooms = [room(r, size=(8 + 4 * i, 6 + 3 * (i % 2)), pillars=3 + 2 * i) for i, r in enumerate(rngs)]
    p = ScanContextParams(exclude_recent_s=5.0)
    # keyframes 0..2 visit three rooms, keyframe 3 comes back to room 0 turned, keyframe 4 stays in room 0 soon
    seq = [rooms[0], rooms[1], rooms[2], yawed(rooms[0], 1.0), yawed(rooms[0], 1.1)]
    times = np.array([0.0, 10.0, 20.0, 30.0, 32.0])
    descs = np.stack([descriptor(s, p) for s in seq])
    found = {(c.query, c.match) for c in loop_candidates(descs, times, p)}
    assert (3, 0) in found and (4, 0) in found
    assert (4, 3) not in found  # only 2 s apart
    assert not any(q in (1, 2) for q, _ in found)

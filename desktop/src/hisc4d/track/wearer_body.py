"""The wearer's own body in its LiDAR's frames: the returns on its shoulders and arms, and on a second person
walking close beside it, lie at the same ranges; the wearer's placed mesh (Baseline 2) tells them apart."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from hisc4d.body.layer import BodyModel
from hisc4d.metrics.results import PersonResult
from hisc4d.track.second_person import posed

CHUNK = 50  # frames posed at once


class WearerBody:
    def __init__(self, body: BodyModel, wearer: PersonResult, margin_m: float = 0.08, reach_m: float = 1.5):
        self.body, self.wearer, self.margin, self.reach = body, wearer, margin_m, reach_m
        self._start, self._verts = -1, None

    def _vertices(self, i: int) -> np.ndarray:
        start = i - i % CHUNK
        if start != self._start:
            w = self.wearer
            self._verts, _ = posed(self.body, w.poses[start:start + CHUNK], w.trans[start:start + CHUNK], w.betas)
            self._start = start
        return self._verts[i - start]

    def outside(self, i: int, points_world: np.ndarray, sensor_position: np.ndarray) -> np.ndarray:
        """Mask of the points of frame i farther than the margin from the wearer's mesh."""
        keep = np.ones(len(points_world), bool)
        near = np.flatnonzero(np.linalg.norm(points_world - sensor_position, axis=1) < self.reach)
        if len(near) == 0 or not self.wearer.valid[i]:
            return keep
        d, _ = cKDTree(self._vertices(i)).query(points_world[near], distance_upper_bound=self.margin)
        keep[near[np.isfinite(d)]] = False
        return keep

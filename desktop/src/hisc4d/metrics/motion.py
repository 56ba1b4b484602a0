"""Motion metrics of one person's SMPL sequence (paper Sec. 5.2): CD_foot, FSE, ACC, GLE, and the stable-foot rule
they share with the contact and sliding losses (Sec. 3.2).

The paper's equations square the distances of CD_foot, ACC and GLE while its text and tables give them as
distances (mm) and an acceleration (m/s^2); `squared=False` (default) gives the quantity in the tables' units,
`squared=True` the equation as printed."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

STABLE_MOVE_M = 0.02  # paper: a foot that moved less than 2 cm (and less than the other foot) is stable


def stable_feet(vertices: np.ndarray, left: np.ndarray, right: np.ndarray,
                max_move_m: float = STABLE_MOVE_M) -> np.ndarray:
    """(k, 2) booleans, left and right: foot f is stable at frame i when its vertices moved on average less than
    max_move_m since frame i-1 and less than the other foot's did (paper Sec. 3.2). Frame 0 has no movement and no
    stable foot. vertices (k, V, 3); left, right: the vertex indices of each foot."""
    v = np.asarray(vertices, np.float64)
    out = np.zeros((v.shape[0], 2), bool)
    if v.shape[0] < 2:
        return out
    move = np.stack([np.linalg.norm(v[1:, idx] - v[:-1, idx], axis=-1).mean(axis=1) for idx in (left, right)], 1)
    out[1:, 0] = (move[:, 0] < max_move_m) & (move[:, 0] < move[:, 1])
    out[1:, 1] = (move[:, 1] < max_move_m) & (move[:, 1] < move[:, 0])
    return out


def _stable_sets(stable: np.ndarray, left: np.ndarray, right: np.ndarray):
    for i in range(stable.shape[0]):
        parts = [idx for idx, s in zip((left, right), stable[i]) if s]
        if parts:
            yield i, np.concatenate(parts)


def cd_foot(vertices: np.ndarray, left: np.ndarray, right: np.ndarray, ground, squared: bool = False) -> float:
    """CD_foot, the stable foot's Chamfer distance to the ground, computed as L_cont:
        (1/k') sum_j (1/|F_j|) sum_{v in F_j} min_{p in S} ||v - p||_2  (squared in the printed equation),
    F_j the stable foot vertices of frame j, S the ground: (N, 3) points or a function giving the distance of
    (n, 3) points to the surface (e.g. metrics.scene.mesh_distance); over the k' frames with a stable foot.
    Metres (m^2 when squared). NaN when no frame has a stable foot."""
    distance = ground if callable(ground) else (lambda p, t=cKDTree(np.asarray(ground, np.float64)): t.query(p)[0])
    v = np.asarray(vertices, np.float64)
    per_frame = []
    for i, idx in _stable_sets(stable_feet(v, left, right), left, right):
        d = distance(v[i, idx])
        per_frame.append(np.mean(d ** 2 if squared else d))
    return float(np.mean(per_frame)) if per_frame else float("nan")


def fse(vertices: np.ndarray, left: np.ndarray, right: np.ndarray) -> float:
    """FSE, foot sliding, computed as L_sld: ||E(F_i) - E(F_{i-1})||_2 averaged over consecutive frames, E the mean
    of the stable foot vertices F_i of frame i taken at frames i and i-1 (the same vertices, so a change of the
    stable foot is no slide). The paper divides by k-1, the number of frame pairs; a pair without a stable foot has
    no term, so the mean is over the pairs that have one. Metres; NaN when none has."""
    v = np.asarray(vertices, np.float64)
    slides = [np.linalg.norm(v[i, idx].mean(0) - v[i - 1, idx].mean(0))
              for i, idx in _stable_sets(stable_feet(v, left, right), left, right)]
    return float(np.mean(slides)) if slides else float("nan")


def acc(pelvis: np.ndarray, dt_s: float, squared: bool = False) -> float:
    """ACC, the pelvis acceleration: 1/((n-2) dt^2) sum_{i=2}^{n-1} ||T_{i+1} - 2 T_i + T_{i-1}||_2 over the n
    frames' pelvis translations T (squared norms in the printed equation). m/s^2 (m^2/s^2 when squared)."""
    t = np.asarray(pelvis, np.float64)
    if len(t) < 3:
        return float("nan")
    d2 = np.linalg.norm(t[2:] - 2 * t[1:-1] + t[:-2], axis=1)
    return float(np.sum(d2 ** 2 if squared else d2) / ((len(t) - 2) * dt_s ** 2))


def gle(vertices: np.ndarray, feet: np.ndarray, squared: bool = False) -> float:
    """GLE, the global localisation error of a walk that ends where it began: ||F(M_1) - F(M_n)||_2 between the
    foot positions (mean of the foot vertices `feet`) of the first and the last mesh (squared in the printed
    equation). Metres. Only for the first person."""
    v = np.asarray(vertices, np.float64)
    d = np.linalg.norm(v[0, feet].mean(0) - v[-1, feet].mean(0))
    return float(d ** 2 if squared else d)

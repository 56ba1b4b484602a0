"""Which verified loops the pose graph may trust: each must agree with the odometry within what the front end's
drift explains, and the loops kept must agree with each other (pairwise consistency, as in PCM, Mangelson et al.
2018).

Uncertainties are 6x6 covariances of a relative pose a_T_b as a small twist [rotation, translation] applied on the
left in frame a (a_T_b = exp(xi) a_T_b_hat), the convention of Open3D's point-cloud information matrices. The
odometry edges' covariances come from a drift model of the front end, not from ICP: ICP's information counts
points, so it calls every keyframe edge and every loop equally sure to the millimetre, and a loop that slid 0.4 m
along a hall then bends a good trajectory as much as a right loop straightens a bad one."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

from hisc4d.slam.trajectory import invert


@dataclass(frozen=True)
class FrontEndDrift:
    """How far a front end's relative poses are off, one sigma per axis: a share of the distance travelled and of
    the angle turned, plus a floor for keyframes that barely moved."""
    translation_pct: float = 0.5       # % of the distance travelled
    rotation_deg_per_m: float = 0.02
    rotation_pct: float = 0.1          # % of the angle turned
    floor_m: float = 0.005
    floor_deg: float = 0.02


# hisc-odom's measured drift is 0.02-0.17 % of the path (docs/benchmarks.md, device odometry); its goal is 0.5 %.
HISC_ODOM_DRIFT = FrontEndDrift()
# A trajectory from elsewhere (hisc4d map --odom) has no known drift: assume a poor odometry's.
UNKNOWN_DRIFT = FrontEndDrift(translation_pct=3.0, rotation_deg_per_m=0.5, rotation_pct=1.0)


@dataclass(frozen=True)
class GateParams:
    probability: float = 0.99  # of the chi-square test of each residual (6 degrees of freedom)
    loop_floor_m: float = 0.02      # a loop's ICP is no better than this, whatever its point count says
    loop_floor_deg: float = 0.2


def adjoint(T: np.ndarray) -> np.ndarray:
    """Ad(T) for twists [rotation, translation]: T exp(xi) T^-1 = exp(Ad(T) xi)."""
    R, p = T[:3, :3], T[:3, 3]
    skew = np.array([[0, -p[2], p[1]], [p[2], 0, -p[0]], [-p[1], p[0], 0]])
    out = np.zeros((6, 6))
    out[:3, :3] = out[3:, 3:] = R
    out[3:, :3] = skew @ R
    return out


def moved(cov: np.ndarray, T: np.ndarray) -> np.ndarray:
    """A covariance in frame b expressed in frame a, T = a_T_b."""
    A = adjoint(T)
    return A @ cov @ A.T


def log_twist(T: np.ndarray) -> np.ndarray:
    """[rotation vector, translation] of a small transform."""
    return np.r_[Rotation.from_matrix(T[:3, :3]).as_rotvec(), T[:3, 3]]


def edge_covariance(target_T_source: np.ndarray, drift: FrontEndDrift) -> np.ndarray:
    """Covariance of one odometry edge under the drift model (diagonal: rotation, translation)."""
    d = float(np.linalg.norm(target_T_source[:3, 3]))
    turned = float(np.linalg.norm(Rotation.from_matrix(target_T_source[:3, :3]).as_rotvec()))
    s_t = drift.floor_m + drift.translation_pct / 100 * d
    s_r = np.radians(drift.floor_deg + drift.rotation_deg_per_m * d) + drift.rotation_pct / 100 * turned
    return np.diag([s_r ** 2] * 3 + [s_t ** 2] * 3)


def loop_covariance(information: np.ndarray, rmse_m: float, p: GateParams) -> np.ndarray:
    """ICP's information (unit per correspondence) scaled by the residual, plus the floor: its weak directions
    (along a hall) stay weak, its strong ones are no surer than the floor."""
    info = np.asarray(information) / max(rmse_m, 1e-3) ** 2
    floor = np.diag([np.radians(p.loop_floor_deg) ** 2] * 3 + [p.loop_floor_m ** 2] * 3)
    return np.linalg.pinv(info) + floor


class OdometryChain:
    """Relative poses between any two keyframes along the odometry edges with their covariances, from running
    sums: Sigma_0b = Sigma_0a + Ad(0_T_a) Sigma_ab Ad(0_T_a)^T, so Sigma_ab comes back from two prefix sums."""

    def __init__(self, edge_poses: list[np.ndarray], edge_covariances: list[np.ndarray]):
        """Edge k - 1 joins keyframes k - 1 and k: its pose (k-1)_T_k and covariance (in frame k - 1)."""
        self.poses = [np.eye(4)]  # 0_T_k
        self.prefix = [np.zeros((6, 6))]
        for T, cov in zip(edge_poses, edge_covariances):
            self.prefix.append(self.prefix[-1] + moved(cov, self.poses[-1]))
            self.poses.append(self.poses[-1] @ T)

    def relative(self, a: int, b: int) -> tuple[np.ndarray, np.ndarray]:
        """(a_T_b, its covariance in frame a)."""
        lo, hi = min(a, b), max(a, b)
        lo_T_0 = invert(self.poses[lo])
        T = lo_T_0 @ self.poses[hi]
        cov = moved(self.prefix[hi] - self.prefix[lo], lo_T_0)
        if a > b:
            return invert(T), moved(cov, invert(T))
        return T, cov


def compose(*parts: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The product of relative poses with independent covariances, in the first one's frame."""
    T, cov = np.eye(4), np.zeros((6, 6))
    for Ti, ci in parts:
        cov = cov + moved(ci, T)
        T = T @ Ti
    return T, cov


def inverse(part: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    T, cov = part
    return invert(T), moved(cov, invert(T))


def mahalanobis2(T: np.ndarray, cov: np.ndarray) -> float:
    """Squared Mahalanobis distance of a transform that should be the identity."""
    e = log_twist(T)
    return float(e @ np.linalg.solve(cov, e))


def consistent_loops(chain: OdometryChain, loops: list[tuple[int, int, np.ndarray, np.ndarray]],
                     p: GateParams = GateParams()) -> tuple[list[bool], list[float]]:
    """Loops (query, match, match_T_query, covariance) that agree with the odometry and, of those, the largest
    set found (greedily, most agreeing first) whose every pair closes its cycle
    match_i -> query_i -> query_j -> match_j -> match_i. Returns the kept flags and each loop's squared
    Mahalanobis distance to the odometry."""
    limit = chi2.ppf(p.probability, 6)
    d2 = []
    for q, m, L, cov in loops:
        T, c = compose((L, cov), chain.relative(q, m))
        d2.append(mahalanobis2(T, c))
    alive = [i for i, v in enumerate(d2) if v <= limit]
    agree = {i: set() for i in alive}
    for x, i in enumerate(alive):
        qi, mi, Li, ci = loops[i]
        for j in alive[x + 1:]:
            qj, mj, Lj, cj = loops[j]
            T, c = compose((Li, ci), chain.relative(qi, qj), inverse((Lj, cj)), chain.relative(mj, mi))
            if mahalanobis2(T, c) <= limit:
                agree[i].add(j)
                agree[j].add(i)
    kept: list[int] = []
    for i in sorted(alive, key=lambda i: (-len(agree[i]), d2[i])):
        if all(j in agree[i] for j in kept):
            kept.append(i)
    flags = [i in kept for i in range(len(loops))]
    return flags, d2

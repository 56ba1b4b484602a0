"""The refiner's results in an output folder (docs/refine.md): one npz per person and method with SMPL parameters
at the LiDAR frame times, in the calibrated world W (Z up)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hisc4d.errors import file_error

PERSONS_DIR = "persons"
POINTS_FILE = "points.npz"


@dataclass
class PersonResult:
    role: str
    method: str
    lidar_time_s: np.ndarray  # (F,) sensor clock
    poses: np.ndarray         # (F, 72) SMPL axis-angle; the world placement (Z up) folded into pose[:3]
    trans: np.ndarray         # (F, 3) m
    betas: np.ndarray         # (10,)
    valid: np.ndarray         # (F,) frames the method gives

    def save(self, out_dir: Path) -> Path:
        path = Path(out_dir) / PERSONS_DIR / self.role / f"{self.method}.npz"
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(path, lidar_time_s=self.lidar_time_s, poses=self.poses, trans=self.trans, betas=self.betas,
                 valid=self.valid)
        return path


def load_person(path: Path) -> PersonResult:
    path = Path(path)
    try:
        z = np.load(path)
    except (OSError, ValueError) as exc:
        raise file_error(path, f"not a readable npz ({exc})") from None
    missing = {"lidar_time_s", "poses", "trans", "betas"} - set(z.files)
    if missing:
        raise file_error(path, f"lacks {', '.join(sorted(missing))}")
    n = len(z["lidar_time_s"])
    poses, trans = np.asarray(z["poses"], np.float64).reshape(n, 72), np.asarray(z["trans"], np.float64).reshape(n, 3)
    valid = np.asarray(z["valid"], bool) if "valid" in z.files else np.ones(n, bool)
    return PersonResult(path.parent.name, path.stem, np.asarray(z["lidar_time_s"], np.float64), poses, trans,
                        np.asarray(z["betas"], np.float64).ravel()[:10], valid)


def person_results(out_dir: Path) -> list[PersonResult]:
    root = Path(out_dir) / PERSONS_DIR
    if not root.is_dir():
        return []
    return [load_person(p) for p in sorted(root.glob("*/*.npz")) if p.name != POINTS_FILE]


@dataclass
class PersonPoints:
    """The person's LiDAR points frame by frame (the tracker's output), in each scan's sensor frame."""
    lidar_time_s: np.ndarray     # (F,)
    counts: np.ndarray           # (F,)
    points: np.ndarray           # (sum counts, 3)
    world_T_lidar: np.ndarray    # (F, 4, 4) the scan's pose in W

    def frame(self, i: int) -> np.ndarray:
        start = int(self.counts[:i].sum())
        return self.points[start:start + int(self.counts[i])]


def load_points(out_dir: Path, role: str) -> PersonPoints | None:
    path = Path(out_dir) / PERSONS_DIR / role / POINTS_FILE
    if not path.is_file():
        return None
    z = np.load(path)
    return PersonPoints(z["lidar_time_s"], z["counts"], z["points"], z["world_T_lidar"])

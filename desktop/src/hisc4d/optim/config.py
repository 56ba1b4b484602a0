"""The optimizer's settings: loss weights, learning rate, iterations per stage, windows, resolutions.

Read from a JSON file (`default_weights.json` in this package is the default). Weights: the paper (Sec. 4) gives
Adam, learning rate 0.001, 500-frame windows and 50/40/110 iterations, but its weight list is garbled; the values
are those of the published optimizer (docs/refine.md).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

from hisc4d.errors import file_error

DEFAULT_FILE = Path(__file__).with_name("default_weights.json")
LOSS_NAMES = ("trans", "rot", "pose", "jts", "sld", "prior", "pen", "cont", "coll", "l2h", "v2p", "p2m")


@dataclass(frozen=True)
class OptimConfig:
    weights: dict[str, float] = field(default_factory=dict)
    learning_rate: float = 0.001
    iterations: tuple[int, int, int] = (50, 40, 110)
    window: int = 500
    fixed_boundary_frames: int = 10   # leading frames of a window held at the previous window's result
    seed: int = 0
    stable_foot_move_m: float = 0.02  # a foot that moved less (and less than the other) is standing
    p2m_threshold: float = 0.15       # squared distances above it count as this (m^2, as in the paper)
    p2m_from_stage: int = 3           # L_p2m enters once the body is near (paper: "in the later stages")
    reassign_every: int = 5           # iterations between nearest-neighbour searches of v2p and p2m
    penetration_reassign_every: int = 10  # ... and of L_pen's vertex pairs (the body's own shape changes slowly)
    lidar_columns: int = 1024
    lidar_rows: int = 128
    lidar_vfov_deg: float = 45.0
    max_points_per_frame: int = 1024
    collision_voxel_m: float = 0.05   # vertex subsample for L_coll (one vertex per voxel of the rest mesh)
    collision_margin_m: float = 0.25  # L_coll looks at vertices nearer the scene than this at a stage's start
    collision_tolerance_m: float = 0.02  # L_coll ignores penetrations shallower than this: the scene mesh's accuracy
                                         # (an OS1's range precision is 1-3 cm; scene_collision)
    scene_max_inside: float = 0.1     # frames whose initial body has more of its L_coll vertices behind the scene
                                      # surface take no L_cont, L_coll (both soles under a floor: about 4 %)
    penetration_voxel_m: float = 0.06  # the same per body region for L_pen
    penetration_beyond_imu: bool = True  # L_pen counts only depth beyond the suit's own pose (self_penetration)
    foot_toe_stride: int = 12         # every n-th toe vertex joins the heel vertices in the foot sets
    field_voxel_m: float = 0.02
    field_block: int = 8
    field_margin_m: float = 0.3

    def __post_init__(self):
        missing = [n for n in LOSS_NAMES if n not in self.weights]
        if missing:
            raise ValueError(f"weights missing for {', '.join(missing)}")
        if len(self.iterations) != 3 or min(self.iterations) < 0:
            raise ValueError("iterations: three non-negative counts, one per stage")
        if not 0 <= self.fixed_boundary_frames < self.window - 2:
            raise ValueError("fixed_boundary_frames must be less than window - 2")

    def weight(self, name: str) -> float:
        return float(self.weights[name])

    def with_changes(self, **changes) -> "OptimConfig":
        return OptimConfig(**{**asdict(self), **changes})

    def fingerprint(self) -> str:
        return hashlib.sha256(json.dumps(asdict(self), sort_keys=True).encode()).hexdigest()[:16]


def load_config(path: str | Path | None = None) -> OptimConfig:
    """The settings in `path` (JSON), else the package default; unknown or wrong keys name the file."""
    path = Path(path) if path is not None else DEFAULT_FILE
    try:
        data = json.loads(path.read_text())
    except OSError as e:
        raise file_error(path, f"cannot read: {e.strerror}") from None
    except json.JSONDecodeError as e:
        raise file_error(path, f"not JSON: {e}") from None
    if not isinstance(data, dict):
        raise file_error(path, "expected a JSON object of settings")
    known = {f.name for f in fields(OptimConfig)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise file_error(path, f"unknown settings {', '.join(unknown)}")
    if "iterations" in data:
        data["iterations"] = tuple(data["iterations"])
    try:
        return OptimConfig(**data)
    except (TypeError, ValueError) as e:
        raise file_error(path, str(e)) from None

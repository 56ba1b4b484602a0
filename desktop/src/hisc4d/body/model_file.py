"""SMPL model files: official `.pkl` (Python 2 pickles whose arrays may be chumpy objects: read without
chumpy) and `.npz`, and the open model that ships with the package. All arrays come back as numpy."""

from __future__ import annotations

import os
import pickle
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hisc4d.errors import HiscError, file_error

OPEN_MODEL = Path(__file__).resolve().parent / "data" / "open_body_model.npz"
ENV_VAR = "HISC4D_BODY_MODEL"
JOINT_NAMES = (
    "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee", "spine2", "left_ankle", "right_ankle",
    "spine3", "left_foot", "right_foot", "neck", "left_collar", "right_collar", "head", "left_shoulder",
    "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist", "left_hand", "right_hand",
)
PARENTS = (-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21)
REQUIRED = ("v_template", "f", "shapedirs", "J_regressor", "weights", "kintree_table")
GENDERS = ("neutral", "male", "female")


@dataclass
class ModelFile:
    path: Path
    gender: str
    v_template: np.ndarray    # (V, 3)
    faces: np.ndarray         # (F, 3) int64
    shapedirs: np.ndarray     # (V, 3, S)
    posedirs: np.ndarray | None  # (V, 3, 207), None when all zero
    j_regressor: np.ndarray   # (24, V) dense
    weights: np.ndarray       # (V, 24)
    parents: tuple[int, ...]
    provenance: str
    licence: str


class _ChumpyStandIn:
    """Takes the place of chumpy's Ch while unpickling; its state holds the array as 'x'."""

    def __init__(self, *args, **kwargs):
        self.x = None

    def __setstate__(self, state):
        self.x = state.get("x") if isinstance(state, dict) else state


class _NoChumpyUnpickler(pickle.Unpickler):
    def find_class(self, module, name):
        if module.startswith("chumpy"):
            return _ChumpyStandIn
        return super().find_class(module, name)


def _plain(value):
    if isinstance(value, _ChumpyStandIn):
        value = value.x
    if hasattr(value, "toarray"):  # scipy sparse J_regressor
        value = value.toarray()
    return value


def _read_pkl(path: Path) -> dict:
    with open(path, "rb") as fh:
        try:
            data = _NoChumpyUnpickler(fh, encoding="latin1").load()
        except Exception as exc:  # a pickle can fail in many ways; each is a broken model file to the user
            raise file_error(path, f"not a readable SMPL pickle ({type(exc).__name__}: {exc})") from None
    if not isinstance(data, dict):
        raise file_error(path, "not an SMPL model (the pickle is not a dictionary)")
    return {k: _plain(v) for k, v in data.items()}


def _read_npz(path: Path) -> dict:
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except (OSError, ValueError) as exc:
        raise file_error(path, f"not a readable .npz model ({exc})") from None


def _gender_of(path: Path, data: dict) -> str:
    if "gender" in data:
        return str(data["gender"])
    name = path.name.lower()
    for g in ("female", "male", "neutral"):  # female first: "male" is inside it
        if g in name or (g != "neutral" and f"_{g[0]}_" in name):
            return g
    return "neutral"


def read_model_file(path: str | Path) -> ModelFile:
    path = Path(path)
    if not path.is_file():
        raise file_error(path, "no such body model file")
    data = _read_pkl(path) if path.suffix == ".pkl" else _read_npz(path)
    for key in REQUIRED:
        if key not in data or data[key] is None:
            raise file_error(path, f"{key}: missing (not an SMPL model file)")
    v = np.asarray(data["v_template"], np.float64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise file_error(path, f"v_template: shape {v.shape}, expected (V, 3)")
    n = v.shape[0]
    faces = np.asarray(data["f"]).astype(np.int64)
    shapedirs = np.asarray(data["shapedirs"], np.float64)
    j_reg = np.asarray(data["J_regressor"], np.float64)
    weights = np.asarray(data["weights"], np.float64)
    kintree = np.asarray(data["kintree_table"]).astype(np.int64)
    checks = [
        ("f", faces.ndim == 2 and faces.shape[1] == 3 and faces.min() >= 0 and faces.max() < n, "(F, 3) indices"),
        ("shapedirs", shapedirs.ndim == 3 and shapedirs.shape[:2] == (n, 3) and shapedirs.shape[2] >= 10,
         "(V, 3, >=10)"),
        ("J_regressor", j_reg.shape == (24, n), "(24, V)"),
        ("weights", weights.shape == (n, 24), "(V, 24)"),
        ("kintree_table", kintree.shape == (2, 24), "(2, 24)"),
    ]
    for key, ok, want in checks:
        if not ok:
            raise file_error(path, f"{key}: shape {np.asarray(data[key]).shape}, expected {want}")
    parents = tuple(int(p) if p < 24 else -1 for p in (kintree[0] % (1 << 32)))
    parents = tuple(-1 if i == 0 else p for i, p in enumerate(parents))
    if parents != PARENTS:
        raise file_error(path, f"kintree_table: parents {parents} are not SMPL's 24-joint tree")
    posedirs = None
    if "posedirs" in data and data["posedirs"] is not None:
        pd = np.asarray(data["posedirs"], np.float64)
        if pd.shape != (n, 3, 207):
            raise file_error(path, f"posedirs: shape {pd.shape}, expected (V, 3, 207)")
        posedirs = pd if np.any(pd) else None
    return ModelFile(
        path=path,
        gender=_gender_of(path, data),
        v_template=v,
        faces=faces,
        shapedirs=shapedirs,
        posedirs=posedirs,
        j_regressor=j_reg,
        weights=weights,
        parents=parents,
        provenance=str(data.get("provenance", "official SMPL model file (not redistributable)")),
        licence=str(data.get("licence", "see the SMPL model licence, smpl.is.tue.mpg.de")),
    )


def find_model_file(model: str | Path | None = None, gender: str = "neutral") -> Path:
    """`model` (a file, or a folder of SMPL files), else $HISC4D_BODY_MODEL, else the open model."""
    if gender not in GENDERS:
        raise HiscError(f"unknown gender '{gender}' (one of {', '.join(GENDERS)})")
    choice = model if model is not None else os.environ.get(ENV_VAR)
    if not choice:
        if not OPEN_MODEL.is_file():
            raise file_error(OPEN_MODEL, "the open body model is missing from the package")
        return OPEN_MODEL
    path = Path(choice)
    if path.is_dir():
        candidates = sorted(p for p in path.iterdir() if p.suffix in (".pkl", ".npz"))
        for p in candidates:
            name = p.name.lower()
            if gender == "male" and "female" in name:
                continue
            if gender in name or f"_{gender[0]}_" in name:
                return p
        raise file_error(path, f"no {gender} SMPL model file (.pkl or .npz) in this folder")
    if not path.is_file():
        raise file_error(path, "no such body model file")
    return path

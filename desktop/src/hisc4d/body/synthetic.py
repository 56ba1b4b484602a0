"""Random but well-formed model files in the official SMPL layout: the official ones are licensed, and the
tests and benchmarks of the layer need files of the official sizes to run anywhere."""

from __future__ import annotations

import numpy as np

from hisc4d.body.model_file import PARENTS


def synthetic_smpl(seed: int = 0, n_vertices: int = 800, n_betas: int = 10) -> dict:
    rng = np.random.default_rng(seed)
    joints = np.zeros((24, 3))
    for j in range(1, 24):  # a tree of bones of 5-25 cm
        joints[j] = joints[PARENTS[j]] + rng.normal(0, 0.12, 3)
    owner = rng.integers(0, 24, n_vertices)
    v = joints[owner] + rng.normal(0, 0.05, (n_vertices, 3))
    weights = np.zeros((n_vertices, 24))
    weights[np.arange(n_vertices), owner] = rng.uniform(0.5, 1.0, n_vertices)
    second = rng.integers(0, 24, n_vertices)
    weights[np.arange(n_vertices), second] += rng.uniform(0.0, 0.5, n_vertices)
    weights /= weights.sum(1, keepdims=True)
    j_reg = np.zeros((24, n_vertices))
    for j in range(24):
        idx = rng.choice(n_vertices, 8, replace=False)
        j_reg[j, idx] = rng.uniform(0.1, 1.0, 8)
    j_reg /= j_reg.sum(1, keepdims=True)
    faces = np.stack([rng.choice(n_vertices, 3, replace=False) for _ in range(2 * n_vertices)])
    kintree = np.array([[4294967295] + list(PARENTS[1:]), list(range(24))], dtype=np.int64)
    return {
        "v_template": v,
        "f": faces.astype(np.uint32),
        "shapedirs": rng.normal(0, 0.01, (n_vertices, 3, n_betas)),
        "posedirs": rng.normal(0, 0.005, (n_vertices, 3, 207)),
        "J_regressor": j_reg,
        "weights": weights,
        "kintree_table": kintree,
    }

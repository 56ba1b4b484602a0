#!/usr/bin/env python3
"""Build the open SMPL-layout body model from the `anny` package alone (Apache-2.0 code, CC0 MakeHuman assets).

    .venv/bin/python desktop/tools/make_open_body_model.py [-o desktop/src/hisc4d/body/data/open_body_model.npz]

No SMPL file is read or downloaded: everything comes from anny's own MakeHuman-derived mesh, skeleton, skinning
weights, phenotype blend shapes and its WHO-calibrated phenotype sampler. The output has the keys of an official
SMPL model file (v_template, f, shapedirs, posedirs, J_regressor, weights, kintree_table) plus joint_names,
provenance, licence and gender, all float64 / int64 / unicode (loads with allow_pickle=False).

Steps (docs/body-model.md says why):
 1. anny.Anny(rig="anny", topology="anny-noeyes-notongue"): the MakeHuman body without eyes and tongue, which is
    one closed, manifold, outward-oriented triangle mesh (13,348 vertices).
 2. Sample adult phenotypes with anny's SimpleShapeDistribution (age 20-60 years, gender ~ Beta(0.5, 0.5),
    height/weight/muscle/proportions from its calibrated conditional Beta laws), fixed seed.
 3. Re-pose every sample from anny's A-pose to SMPL's T-pose with its own skeleton and skinning weights (arms
    along +-X, elbows straight, palms down, legs 2 degrees abducted, feet kept flat, outer toes spread a little
    so that they no longer cross).
 4. Convert axes (anny: Z up, -Y forward -> SMPL: Y up, +Z forward, +X = the body's left), put each sample's
    pelvis joint at the origin.
 5. Merge anny's 104 bones into the 24 SMPL joints by name; joints at anny's bone heads; the merged weights are
    diffused a little around shoulders, elbows, hips and knees (no folded faces when bent).
 6. J_regressor: per joint, non-negative least squares over nearby vertices, fitted across sampled shapes.
 7. Shape space: PCA of the T-posed samples; v_template = mean; shapedirs scaled to unit-variance coefficients.
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.metadata
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
DEFAULT_OUT = REPO / "desktop" / "src" / "hisc4d" / "body" / "data" / "open_body_model.npz"

# ---- settings (all of them go into the provenance string) -------------------------------------------------
ANNY_RIG = "anny"
ANNY_TOPOLOGY = "anny-noeyes-notongue"
SEED = 20240613
N_SAMPLES = 1000          # phenotypes sampled for the shape space
N_REGRESSOR_FIT = 100     # of them, used to fit J_regressor
N_REGRESSOR_TEST = 200    # others, used to report its error
N_SHAPE = 16              # shape components kept (SMPL has 10; use the first 10 for an SMPL-sized beta)
AGE_RANGE_YEARS = (20.0, 60.0)
GENDER_BETA = (0.5, 0.5)  # U-shaped: mostly near-male or near-female bodies, mean 0.5
LEG_ABDUCTION_DEG = 2.0   # each leg, hip->ankle line vs. vertical, in the frontal plane
CLAVICLE_SHARE = 0.2      # share of the arm raise taken by the clavicle, then by shoulder01 (of what is left)
SHOULDER_SHARE = 0.2
TOE_SPREAD_DEG = {"toe4-1": 4.0, "toe5-1": 8.0}  # outward, about the vertical, at the toes' bases
# Skinning-weight diffusion around the limb joints (anny's weights fold a few faces inside a 90-degree elbow or a
# lowered arm's armpit otherwise): Jacobi half-steps over the mesh graph, fading out at SMOOTH_RADIUS_M.
SMOOTH_JOINTS = ("left_shoulder", "right_shoulder", "left_elbow", "right_elbow",
                 "left_hip", "right_hip", "left_knee", "right_knee")
SMOOTH_RADIUS_M = 0.15
SMOOTH_STEPS = 32

JOINT_NAMES = (
    "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee", "spine2", "left_ankle", "right_ankle",
    "spine3", "left_foot", "right_foot", "neck", "left_collar", "right_collar", "head", "left_shoulder",
    "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist", "left_hand", "right_hand",
)
PARENTS = (-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21)

# SMPL joint -> the anny bones whose heads place it (their mean). Left = the body's left = anny ".L" (+X).
JOINT_PLACEMENT = {
    "pelvis": ["root"],
    "spine1": ["spine04"], "spine2": ["spine02"], "spine3": ["spine01"],
    "neck": ["neck01"], "head": ["head"],
}
for _smpl, _s in (("left", "L"), ("right", "R")):
    JOINT_PLACEMENT.update({
        f"{_smpl}_hip": [f"upperleg01.{_s}"], f"{_smpl}_knee": [f"lowerleg01.{_s}"],
        f"{_smpl}_ankle": [f"foot.{_s}"], f"{_smpl}_foot": [f"toe{i}-1.{_s}" for i in range(1, 6)],
        f"{_smpl}_collar": [f"clavicle.{_s}"], f"{_smpl}_shoulder": [f"upperarm01.{_s}"],
        f"{_smpl}_elbow": [f"lowerarm01.{_s}"], f"{_smpl}_wrist": [f"wrist.{_s}"],
        f"{_smpl}_hand": [f"finger{i}-1.{_s}" for i in range(2, 6)],  # the knuckles (MCP joints)
    })


def bone_to_joint(label: str) -> str | None:
    """The SMPL joint an anny bone's skinning weight goes to (None: inherit the parent bone's joint)."""
    if label in ("root", "pelvis.L", "pelvis.R", "spine05"):
        return "pelvis"
    if label in ("spine04", "spine03"):
        return "spine1"
    if label == "spine02":
        return "spine2"
    if label == "spine01":
        return "spine3"
    if label.startswith("neck"):
        return "neck"
    if label in ("head", "eye.L", "eye.R"):
        return "head"
    if "." not in label:
        return None
    part, side = label.rsplit(".", 1)
    smpl = {"L": "left", "R": "right"}[side]
    table = {
        "upperleg01": "hip", "upperleg02": "hip", "lowerleg01": "knee", "lowerleg02": "knee", "foot": "ankle",
        "clavicle": "collar", "shoulder01": "collar", "upperarm01": "shoulder", "upperarm02": "shoulder",
        "lowerarm01": "elbow", "lowerarm02": "elbow", "wrist": "wrist",
    }
    if part in table:
        return f"{smpl}_{table[part]}"
    if part.startswith("toe"):
        return f"{smpl}_foot"
    if part.startswith("metacarpal"):
        return f"{smpl}_wrist"  # the palm moves with the wrist, as in SMPL
    if part.startswith("finger"):
        return f"{smpl}_hand"   # all finger bones, thumb included
    return None


# ---- small batched rotation helpers (numpy) ---------------------------------------------------------------
def _normalize(x):
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def axis_angle(axis, angle):
    """(B,3) unit axes, (B,) angles -> (B,3,3)."""
    x, y, z = axis[:, 0], axis[:, 1], axis[:, 2]
    k = np.zeros(axis.shape[:1] + (3, 3))
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 0], k[:, 1, 2], k[:, 2, 0], k[:, 2, 1] = -z, y, z, -x, -y, x
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3) + s * k + (1 - c) * (k @ k)


def rotation_between(a, b, fraction=1.0):
    """Smallest rotation taking directions a to b (B,3), or the given fraction of its angle."""
    a, b = _normalize(a), _normalize(b)
    axis = np.cross(a, b)
    sin = np.linalg.norm(axis, axis=-1)
    cos = np.sum(a * b, -1)
    angle = np.arctan2(sin, cos)
    if np.any(sin < 1e-9):
        raise ValueError("degenerate alignment (directions parallel or opposite)")
    return axis_angle(axis / sin[:, None], fraction * angle)


def frame_rotation(x_from, y_from, x_to, y_to):
    """Rotation taking the orthonormalised frame (x_from, y_from) onto (x_to, y_to)."""
    def frame(x, y):
        x = _normalize(x)
        y = _normalize(y - np.sum(y * x, -1, keepdims=True) * x)
        return np.stack([x, y, np.cross(x, y)], -1)
    return frame(x_to, y_to) @ np.swapaxes(frame(x_from, y_from), -1, -2)


# ---- re-posing anny's rest pose to SMPL's T-pose ----------------------------------------------------------
class Skeleton:
    def __init__(self, labels, parents):
        self.labels = list(labels)
        self.parents = [int(p) for p in parents]
        self.index = {l: i for i, l in enumerate(self.labels)}
        order, pending = [], [i for i, p in enumerate(self.parents) if p < 0]
        children = [[] for _ in self.labels]
        for i, p in enumerate(self.parents):
            if p >= 0:
                children[p].append(i)
        while pending:
            i = pending.pop(0)
            order.append(i)
            pending.extend(children[i])
        self.order = order

    def __getitem__(self, label):
        return self.index[label]


def t_pose_transforms(skel: Skeleton, heads: np.ndarray):
    """Rigid transforms (R (B,K,3,3), t (B,K,3)) of every anny bone that take the rest (A-)pose to the T-pose.

    heads: (B, K, 3) rest bone heads in anny's frame (Z up, -Y forward, +X = left). Each bone rotates about its
    own head: G_k = G_parent o (x -> D_k (x - h_k) + h_k), D_k chosen in a single pass down the tree.
    Returns R, t and the palm-down twist that the wrist takes (B, 2: L, R; radians, small: ~2.6 degrees).
    """
    b, k = heads.shape[:2]
    R = np.zeros((b, k, 3, 3))
    t = np.zeros((b, k, 3))
    residual = np.zeros((b, 2))
    h = heads

    for i in skel.order:
        p = skel.parents[i]
        label = skel.labels[i]
        Rp = R[:, p] if p >= 0 else np.broadcast_to(np.eye(3), (b, 3, 3))
        tp = t[:, p] if p >= 0 else np.zeros((b, 3))
        D = np.broadcast_to(np.eye(3), (b, 3, 3)).copy()
        side = label.rsplit(".", 1)[1] if "." in label else None
        s = {"L": 1.0, "R": -1.0}.get(side, 0.0)
        si = 0 if side == "L" else 1
        lateral = np.tile(np.array([s, 0.0, 0.0]), (b, 1))

        def world_to_local(Q):  # a world-frame rotation about the head -> D_k
            return np.swapaxes(Rp, -1, -2) @ Q @ Rp

        def seg(a_label, b_labels):
            tip = np.mean([h[:, skel[x]] for x in b_labels], 0)
            return np.einsum("bij,bj->bi", Rp, tip - h[:, skel[a_label]])

        name = label.rsplit(".", 1)[0]
        arm = [f"upperarm01.{side}", [f"lowerarm01.{side}"]]
        if name in ("clavicle", "shoulder01"):
            share = CLAVICLE_SHARE if name == "clavicle" else SHOULDER_SHARE
            D = world_to_local(rotation_between(seg(*arm), lateral, share))
        elif name == "upperarm01":
            D = world_to_local(rotation_between(seg(*arm), lateral))
        elif name == "lowerarm01":
            D = world_to_local(rotation_between(seg(label, [f"wrist.{side}"]), lateral))
        elif name == "wrist":
            knuckles = [f"finger{j}-1.{side}" for j in range(2, 6)]
            x_h = seg(label, knuckles)
            y_h = np.einsum("bij,bj->bi", Rp, h[:, skel[f"finger2-1.{side}"]] - h[:, skel[f"finger5-1.{side}"]])
            forward = np.tile(np.array([0.0, -1.0, 0.0]), (b, 1))  # index finger ahead of the little one
            swing = rotation_between(x_h, lateral)
            y_sw = _normalize(np.einsum("bij,bj->bi", swing, y_h))
            y_sw = _normalize(y_sw - np.sum(y_sw * lateral, -1, keepdims=True) * lateral)
            residual[:, si] = np.arctan2(np.sum(np.cross(y_sw, forward) * lateral, -1), np.sum(y_sw * forward, -1))
            D = world_to_local(frame_rotation(x_h, y_h, lateral, forward))
        elif name == "upperleg01":
            d = seg(label, [f"foot.{side}"])
            target = d.copy()
            target[:, 0] = s * np.abs(d[:, 2]) * np.tan(np.radians(LEG_ABDUCTION_DEG))
            D = world_to_local(rotation_between(d, target))
        elif name == "foot":
            D = np.swapaxes(Rp, -1, -2).copy()  # keep the foot's rest orientation: flat on the ground
        elif name in TOE_SPREAD_DEG:
            # spread the outer toes a little: anny's 4th and 5th toes cross each other on most bodies
            up = np.tile(np.array([0.0, 0.0, 1.0]), (b, 1))
            D = world_to_local(axis_angle(up, np.full(b, s * np.radians(TOE_SPREAD_DEG[name]))))
        R[:, i] = Rp @ D
        t[:, i] = np.einsum("bij,bj->bi", Rp, h[:, i] - np.einsum("bij,bj->bi", D, h[:, i])) + tp
    return R, t, residual


def to_t_pose(skel, heads, verts, dense_weights):
    """T-posed vertices (B,V,3) and bone heads (B,K,3), anny frame."""
    R, t, twist = t_pose_transforms(skel, heads)
    A = np.concatenate([R, t[..., None]], -1)  # (B,K,3,4)
    blend = np.einsum("vk,bkij->bvij", dense_weights, A)
    v = np.einsum("bvij,bvj->bvi", blend[..., :3], verts) + blend[..., 3]
    parents = np.array(skel.parents)
    p = np.where(parents < 0, 0, parents)
    Rp, tp = R[:, p], t[:, p]
    posed_heads = np.einsum("bkij,bkj->bki", Rp, heads) + tp
    posed_heads[:, 0] = heads[:, 0]
    return v, posed_heads, twist


ANNY_TO_SMPL_AXES = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])  # (x, z, -y); det = +1


# ---- the build ----------------------------------------------------------------------------------------------
def load_anny():
    import torch
    import anny

    model = anny.Anny(rig=ANNY_RIG, topology=ANNY_TOPOLOGY).to(torch.float64)
    return model


def sample_phenotypes(model, n, seed):
    import torch
    from anny.shape_distribution import SimpleShapeDistribution

    f64 = torch.float64
    torch.manual_seed(seed)
    dist = SimpleShapeDistribution(
        model,
        morphological_age_distribution=torch.distributions.Uniform(
            torch.tensor(AGE_RANGE_YEARS[0], dtype=f64), torch.tensor(AGE_RANGE_YEARS[1], dtype=f64)),
        gender_distribution=torch.distributions.Beta(
            torch.tensor(GENDER_BETA[0], dtype=f64), torch.tensor(GENDER_BETA[1], dtype=f64)),
    )
    years, ph = dist.sample(n)
    return years.numpy(), {k: v.numpy() for k, v in ph.items()}


def rest_states(model, phenotypes):
    import torch

    labels = model.phenotype_labels
    P = torch.as_tensor(np.stack([phenotypes[k] for k in labels], 1), dtype=torch.float64)
    none = torch.zeros(1, 0, dtype=torch.float64)
    with torch.no_grad():
        coeffs = model._get_phenotype_blendshape_coefficients(P, none, none)
        rest = model.get_rest_model(coeffs)
    return rest["rest_vertices"].numpy(), rest["rest_bone_heads"].numpy()


def smpl_joint_positions(skel, heads):
    """(B,24,3) from (B,K,3) bone heads (any frame)."""
    return np.stack([np.mean([heads[:, skel[b]] for b in JOINT_PLACEMENT[j]], 0) for j in JOINT_NAMES], 1)


def merged_weights(skel, dense):
    """(V,24): each anny bone's weights go to its SMPL joint (or its nearest ancestor's)."""
    target = []
    for i, label in enumerate(skel.labels):
        j, k = bone_to_joint(label), i
        while j is None:
            k = skel.parents[k]
            j = bone_to_joint(skel.labels[k])
        target.append(JOINT_NAMES.index(j))
    W = np.zeros((dense.shape[0], 24))
    for i, j in enumerate(target):
        W[:, j] += dense[:, i]
    return W, target


def smooth_weights(weights, faces, verts, joints):
    """Diffuse the (V,24) weights over the mesh near SMOOTH_JOINTS; rows stay non-negative and sum to 1."""
    import scipy.sparse as sp

    n = len(verts)
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    adj = sp.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()
    adj = ((adj + adj.T) > 0).astype(np.float64)
    mean_of_neighbours = sp.diags(1.0 / np.asarray(adj.sum(1)).ravel()) @ adj
    d = np.min([np.linalg.norm(verts - joints[JOINT_NAMES.index(j)], axis=1) for j in SMOOTH_JOINTS], 0)
    mask = np.clip(1.5 * (1 - d / SMOOTH_RADIUS_M), 0, 1)[:, None]
    w = weights.copy()
    for _ in range(SMOOTH_STEPS):
        w = w + 0.5 * mask * (mean_of_neighbours @ w - w)
    return w / w.sum(1, keepdims=True)


def check_closed(verts, faces):
    """The template must be one watertight, consistently wound, outward mesh (anny's no-eyes/no-tongue body is)."""
    import trimesh

    tm = trimesh.Trimesh(verts, faces, process=False)
    n_parts = len(trimesh.graph.connected_components(tm.edges, nodes=np.arange(len(verts))))
    if not (tm.is_watertight and tm.is_winding_consistent and tm.volume > 0 and n_parts == 1):
        raise RuntimeError(f"template not closed: watertight {tm.is_watertight}, winding "
                           f"{tm.is_winding_consistent}, volume {tm.volume}, {n_parts} parts")


def mirror_map(verts):
    """Index of each vertex's mirror image (x -> -x) on the (left-right symmetric) MakeHuman mesh."""
    from scipy.spatial import cKDTree

    d, idx = cKDTree(verts).query(verts * np.array([-1.0, 1.0, 1.0]))
    if d.max() > 1e-4:
        raise RuntimeError(f"the template is not left-right symmetric ({d.max() * 1000:.2f} mm)")
    return idx


def mirror_joint(j: int) -> int:
    name = JOINT_NAMES[j]
    for a, b in (("left_", "right_"), ("right_", "left_")):
        if name.startswith(a):
            return JOINT_NAMES.index(b + name[len(a):])
    return j


def fit_j_regressor(verts, joints, weights, mirror, log):
    """Non-negative weights over nearby vertices per joint, summing to 1, fitted over shapes.

    verts (S,V,3), joints (S,24,3), weights (V,24) merged skinning weights: a joint's candidate vertices lie within
    a radius of it (2.5 x its depth under the surface + 6 cm, at most 20 cm) on the body segments it joins (the
    dominant skinning joint is itself, its parent or a child). Non-negative least squares with a small ridge (to
    spread the weights) and a heavily weighted sum-to-one row. Left joints are fitted, right ones mirrored; the
    middle ones are symmetrised.
    """
    from scipy.optimize import nnls
    from scipy.spatial import cKDTree

    mean_v = verts.mean(0)
    mean_j = joints.mean(0)
    tree = cKDTree(mean_v)
    dominant = np.argmax(weights, 1)
    children = {j: [c for c, p in enumerate(PARENTS) if p == j] for j in range(24)}
    reg = np.zeros((24, verts.shape[1]))
    for j in range(24):
        if JOINT_NAMES[j].startswith("right_"):
            continue
        near = [j] + ([PARENTS[j]] if PARENTS[j] >= 0 else []) + children[j]
        depth, _ = tree.query(mean_j[j])
        radius = min(2.5 * depth + 0.06, 0.20)
        cand = np.array(sorted(tree.query_ball_point(mean_j[j], radius)))
        cand = cand[np.isin(dominant[cand], near)]
        X = verts[:, cand, :] - mean_j[j]            # (S, n, 3), local coordinates for conditioning
        A = np.transpose(X, (0, 2, 1)).reshape(-1, len(cand))   # (3S, n)
        y = (joints[:, j, :] - mean_j[j]).reshape(-1)
        lam_sum, lam_ridge = 10.0, 1e-2
        A = np.vstack([A, lam_sum * np.ones((1, len(cand))), lam_ridge * np.eye(len(cand))])
        y = np.concatenate([y, [lam_sum], np.zeros(len(cand))])
        w, _ = nnls(A, y, maxiter=100 * len(cand))
        row = np.zeros(verts.shape[1])
        row[cand] = w / w.sum()
        m = mirror_joint(j)
        if m == j:
            reg[j] = 0.5 * (row + row[mirror])
        else:
            reg[j] = row
            reg[m] = row[mirror]
        log(f"  J_regressor {JOINT_NAMES[j]:>15}: {len(cand):4d} candidates within {radius * 100:4.1f} cm, "
            f"{np.count_nonzero(reg[j] > 1e-6):3d} used")
    return reg


def pca_shape_space(samples, n_comp):
    """samples (N,V,3) -> mean (V,3), shapedirs (V,3,n_comp) for unit-variance coefficients, variance ratios."""
    n = samples.shape[0]
    mean = samples.mean(0)
    X = (samples - mean).reshape(n, -1)
    # Through the (N, N) Gram matrix: same components as an SVD of X, ten times faster for N << 3V
    eigval, eigvec = np.linalg.eigh(X @ X.T)
    order = np.argsort(eigval)[::-1]
    eigval, eigvec = np.clip(eigval[order], 0, None), eigvec[:, order]
    Vt = (eigvec[:, :n_comp].T @ X) / np.sqrt(eigval[:n_comp])[:, None]   # unit principal directions
    var = eigval / (n - 1)
    dirs = (np.sqrt(var[:n_comp])[:, None] * Vt).reshape(n_comp, -1, 3)
    # Sign: a positive coefficient stretches the body vertically (sum over vertices of y * dy > 0)
    for c in range(n_comp):
        if np.sum(mean[:, 1] * dirs[c, :, 1]) < 0:
            dirs[c] *= -1
    return mean, np.transpose(dirs, (1, 2, 0)), var / var.sum()


def versions():
    out = {}
    for pkg in ("anny", "torch", "numpy", "scipy", "roma"):
        try:
            out[pkg] = importlib.metadata.version(pkg)
        except importlib.metadata.PackageNotFoundError:
            out[pkg] = "absent"
    return out


def anny_licence_text():
    """The licence texts shipped with the installed anny package (what our output derives from)."""
    import anny

    pkg = Path(anny.__file__).resolve().parent
    dist = importlib.metadata.distribution("anny")
    apache = next((Path(dist.locate_file(f)) for f in (dist.files or []) if str(f).endswith("licenses/LICENSE")),
                  None)
    cc0 = pkg / "data" / "mpfb2" / "LICENSE.md"
    return apache, cc0


LICENCE = (
    "Open body model of the HiSC4D project. Derived only from the anny package (https://github.com/naver/anny): "
    "its code and non-MakeHuman data files (skinning-weight computation, topology edits, cached bone orientations, "
    "phenotype calibration) are Copyright (c) 2025 NAVER Corp., Apache License 2.0; its body mesh, skeleton and "
    "shape targets are MakeHuman/MPFB2 assets under CC0 1.0 Universal (anny/data/mpfb2/LICENSE.md). This file is "
    "distributed under the Apache License 2.0 (the stricter of the two; attribution: NAVER Corp. for anny, the "
    "MakeHuman community for the CC0 assets). It contains no data from SMPL, SMPL-X or any other licensed body "
    "model; it only follows the SMPL file layout and joint conventions. See docs/body-model.md."
)


def write_npz(path: Path, arrays: dict):
    """np.savez_compressed, but byte-for-byte reproducible (fixed zip timestamps, fixed order)."""
    import io
    import zipfile

    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name, value in arrays.items():
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.asarray(value), allow_pickle=False)
            info = zipfile.ZipInfo(name + ".npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, buf.getvalue(), compresslevel=9)


def build(out_path: Path, log=print):
    t0 = time.time()
    import torch

    torch.set_num_threads(max(1, min(2, os.cpu_count() or 1)))
    model = load_anny()
    log(f"anny model ready ({time.time() - t0:.0f} s): {model.template_vertices.shape[0]} vertices, "
        f"{model.faces.shape[0]} faces, {model.bone_count} bones, phenotypes {model.phenotype_labels}")
    skel = Skeleton(model.bone_labels, model.bone_parents)
    faces = model.faces.numpy().astype(np.int64)
    V = model.template_vertices.shape[0]
    dense = np.zeros((V, model.bone_count))
    np.add.at(dense, (np.arange(V)[:, None], model.vertex_bone_indices.numpy()), model.vertex_bone_weights.numpy())

    years, ph = sample_phenotypes(model, N_SAMPLES + N_REGRESSOR_TEST, SEED)
    verts_all, joints_all = [], []
    chunk = 100
    for s in range(0, len(years), chunk):
        sub = {k: v[s:s + chunk] for k, v in ph.items()}
        v_rest, h_rest = rest_states(model, sub)
        v_t, h_t, _ = to_t_pose(skel, h_rest, v_rest, dense)
        j_t = smpl_joint_positions(skel, h_t)
        pelvis = j_t[:, :1].copy()
        verts_all.append((v_t - pelvis) @ ANNY_TO_SMPL_AXES.T)
        joints_all.append((j_t - pelvis) @ ANNY_TO_SMPL_AXES.T)
    verts_all = np.concatenate(verts_all)
    joints_all = np.concatenate(joints_all)
    log(f"{len(years)} phenotypes sampled and re-posed to the T-pose ({time.time() - t0:.0f} s)")

    weights, _ = merged_weights(skel, dense)
    verts, joints = verts_all[:N_SAMPLES], joints_all[:N_SAMPLES]
    test_v, test_j = verts_all[N_SAMPLES:], joints_all[N_SAMPLES:]

    v_template, shapedirs, ratio = pca_shape_space(verts, N_SHAPE)
    weights = smooth_weights(weights, faces, v_template, joints.mean(0))
    check_closed(v_template, faces)
    log(f"shape PCA: first {N_SHAPE} components explain {100 * ratio[:N_SHAPE].sum():.3f}% of the variance "
        f"(first 10: {100 * ratio[:10].sum():.3f}%); per component: "
        + " ".join(f"{100 * r:.2f}" for r in ratio[:N_SHAPE]))

    log(f"shape space and skinning weights ready ({time.time() - t0:.0f} s)")
    J_regressor = fit_j_regressor(verts[:N_REGRESSOR_FIT], joints[:N_REGRESSOR_FIT], weights,
                                  mirror_map(v_template), log)
    log(f"J_regressor fitted ({time.time() - t0:.0f} s)")
    err = np.linalg.norm(np.einsum("jv,svc->sjc", J_regressor, test_v) - test_j, axis=-1)
    log(f"J_regressor vs. anny's joints on {N_REGRESSOR_TEST} held-out shapes: mean {1000 * err.mean():.2f} mm, "
        f"max {1000 * err.max():.2f} mm; per joint mean/max mm: "
        + ", ".join(f"{n} {1000 * e.mean():.1f}/{1000 * e.max():.0f}" for n, e in zip(JOINT_NAMES, err.T)))
    at_mean = np.linalg.norm(J_regressor @ v_template - joints.mean(0), axis=-1)
    log(f"J_regressor at the mean shape vs. the mean of anny's joints: mean {1000 * at_mean.mean():.2f} mm, "
        f"max {1000 * at_mean.max():.2f} mm ({JOINT_NAMES[int(at_mean.argmax())]})")
    recon = np.einsum("vck,sk->svc", shapedirs, np.linalg.lstsq(
        shapedirs.reshape(-1, N_SHAPE), (test_v - v_template).reshape(len(test_v), -1).T, rcond=None)[0].T)
    recon_err = np.linalg.norm(recon + v_template - test_v, axis=-1)
    log(f"shape space on held-out shapes: vertex error mean {1000 * recon_err.mean():.2f} mm, "
        f"max {1000 * recon_err.max():.2f} mm")

    kintree = np.array([[4294967295] + list(PARENTS[1:]), list(range(24))], dtype=np.int64)
    apache, cc0 = anny_licence_text()
    provenance = json.dumps({
        "generator": "desktop/tools/make_open_body_model.py",
        "source": "anny (PyPI), MakeHuman/MPFB2 CC0 assets; no SMPL data",
        "versions": versions(),
        "anny_model": {"class": "anny.Anny", "rig": ANNY_RIG, "topology": ANNY_TOPOLOGY,
                       "local_changes": "none", "facial_actions": "none", "phenotypes": "default",
                       "phenotype_blendshapes": "compact", "dtype": "float64"},
        "sampling": {"sampler": "anny.shape_distribution.SimpleShapeDistribution", "seed": SEED,
                     "n_samples": N_SAMPLES, "age_years_uniform": AGE_RANGE_YEARS,
                     "gender_beta": GENDER_BETA, "height_weight_muscle_proportions": "sampler's calibrated Betas"},
        "t_pose": {"arms": "shoulder->elbow and elbow->wrist along +-X", "clavicle_share": CLAVICLE_SHARE,
                   "shoulder01_share": SHOULDER_SHARE, "palms": "down, index finger forward",
                   "leg_abduction_deg": LEG_ABDUCTION_DEG,
                   "feet": "rest orientation kept", "toe_spread_deg": TOE_SPREAD_DEG, "spine_neck_head": "anny rest"},
        "axes": "SMPL: +Y up, +Z forward, +X = body's left; metres; origin = pelvis joint (anny 'root' head) "
                "of every sampled shape, so of the mean",
        "joints": {j: JOINT_PLACEMENT[j] for j in JOINT_NAMES},
        "shape": {"components": N_SHAPE, "scaling": "unit variance over the sampled population",
                  "variance_ratio": [round(float(r), 6) for r in ratio[:N_SHAPE]]},
        "J_regressor": {"fit_shapes": N_REGRESSOR_FIT, "method": "NNLS over nearby vertices, sum to 1",
                        "heldout_mean_mm": round(1000 * float(err.mean()), 3)},
        "posedirs": "zeros (no pose correctives)",
        "weights": {"source": "anny rig 'anny' weights summed per SMPL joint (bone_to_joint)",
                    "smoothing": {"joints": SMOOTH_JOINTS, "radius_m": SMOOTH_RADIUS_M, "steps": SMOOTH_STEPS}},
        "licence_files_read": {
            str(x.relative_to(x.parents[i])): hashlib.sha256(x.read_bytes()).hexdigest()
            for x, i in ((apache, 2), (cc0, 3)) if x is not None},
    }, sort_keys=True)
    arrays = dict(
        v_template=v_template.astype(np.float64),
        f=faces,
        shapedirs=shapedirs.astype(np.float64),
        posedirs=np.zeros((V, 3, 207)),
        J_regressor=J_regressor,
        weights=weights,
        kintree_table=kintree,
        joint_names=np.array(JOINT_NAMES),
        provenance=np.array(provenance),
        licence=np.array(LICENCE),
        gender=np.array("neutral"),
    )
    out_path.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_path.with_name(out_path.stem + ".tmp.npz")
    write_npz(tmp, arrays)
    os.replace(tmp, out_path)
    digest = hashlib.sha256(out_path.read_bytes()).hexdigest()[:16]
    log(f"wrote {out_path} ({out_path.stat().st_size / 1e6:.2f} MB, sha256 {digest}) in {time.time() - t0:.0f} s")
    return arrays


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-o", "--out", type=Path, default=DEFAULT_OUT)
    args = ap.parse_args(argv)
    build(args.out)


if __name__ == "__main__":
    sys.exit(main())

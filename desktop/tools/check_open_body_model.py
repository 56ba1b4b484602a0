#!/usr/bin/env python3
"""Check the open body model file and draw it.

    .venv/bin/python desktop/tools/check_open_body_model.py [MODEL.npz] [--image docs/images/open_body_model.png]

Checks (each prints PASS or FAIL; the exit status is 1 when one fails):
  layout      the SMPL keys, shapes, dtypes, kintree, weights and J_regressor rows (non-negative, sum 1)
  mesh        one connected, watertight, manifold, consistently wound mesh of positive volume (trimesh)
  intersect   no self-intersection of the rest mesh (mean shape and shapes +-2 on the first components):
              triangle pairs from a KD-tree of their bounding spheres, adjacent ones left out, exact
              segment-triangle tests both ways
  joints      every regressed joint lies inside the closed surface (generalised winding number), same shapes
  proportions height (top of head to sole) and limb lengths within adult human ranges, for the mean and for
              coefficients +-2 on the first four shape components
  posing      a walking sequence (hips +-30 deg, knees 60, elbows 90, arms down) with a plain numpy LBS of this
              file: the fraction of faces whose normal turns against the rest normal carried by the skinning
              rotation ("inverted"), ~0 required
It needs numpy, scipy, trimesh and matplotlib; not anny, not torch.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
DEFAULT_MODEL = REPO / "desktop" / "src" / "hisc4d" / "body" / "data" / "open_body_model.npz"
DEFAULT_IMAGE = REPO / "docs" / "images" / "open_body_model.png"

JOINT_NAMES = (
    "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee", "spine2", "left_ankle", "right_ankle",
    "spine3", "left_foot", "right_foot", "neck", "left_collar", "right_collar", "head", "left_shoulder",
    "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist", "left_hand", "right_hand",
)
PARENTS = (-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21)
J = {n: i for i, n in enumerate(JOINT_NAMES)}

# Adult ranges (metres) for joint-centre lengths (shorter than surface landmarks such as acromion-radiale), for
# statures from a small adult woman (1.45 m, below the 2nd percentile of most populations) to a tall man (1.95 m).
RANGES = {
    "height": (1.45, 1.95),
    "upper_arm": (0.20, 0.36),     # shoulder joint -> elbow joint
    "forearm": (0.18, 0.31),       # elbow -> wrist
    "thigh": (0.30, 0.52),         # hip -> knee
    "shank": (0.32, 0.55),         # knee -> ankle
    "shoulder_width": (0.27, 0.46),  # between the shoulder joints
}

results: list[tuple[str, bool, str]] = []


def report(name, ok, detail):
    results.append((name, bool(ok), detail))
    print(f"[{'PASS' if ok else 'FAIL'}] {name}: {detail}")


# ---- model ------------------------------------------------------------------------------------------------
class Model:
    def __init__(self, path):
        with np.load(path, allow_pickle=False) as z:
            self.raw = {k: z[k] for k in z.files}
        r = self.raw
        self.v_template = r["v_template"].astype(np.float64)
        self.f = r["f"].astype(np.int64)
        self.shapedirs = r["shapedirs"].astype(np.float64)
        self.posedirs = r["posedirs"].astype(np.float64)
        self.J_regressor = r["J_regressor"].astype(np.float64)
        self.weights = r["weights"].astype(np.float64)
        kt = r["kintree_table"].astype(np.int64)
        self.parents = [-1] + [int(p) for p in kt[0, 1:]]

    def shaped(self, betas=None):
        betas = np.zeros(self.shapedirs.shape[2]) if betas is None else np.asarray(betas, np.float64)
        v = self.v_template + self.shapedirs[:, :, :len(betas)] @ betas
        return v, self.J_regressor @ v

    def pose(self, v, joints, rotations):
        """Numpy LBS: rotations (24,3,3) local (parent-relative) rotations about each joint.

        Returns posed vertices, posed joints and the per-vertex blended 3x3 linear part."""
        G = np.zeros((24, 4, 4))
        for i in range(24):
            local = np.eye(4)
            local[:3, :3] = rotations[i]
            p = self.parents[i]
            local[:3, 3] = joints[i] - (joints[p] if p >= 0 else 0.0)
            G[i] = local if p < 0 else G[p] @ local
        posed_joints = G[:, :3, 3].copy()
        A = G.copy()
        A[:, :3, 3] -= np.einsum("kij,kj->ki", G[:, :3, :3], joints)
        blend = np.einsum("vk,kij->vij", self.weights, A[:, :3, :])
        verts = np.einsum("vij,vj->vi", blend[:, :, :3], v) + blend[:, :, 3]
        # posedirs are zeros in the open model; apply them anyway so that the check stays honest
        if np.any(self.posedirs):
            pf = (rotations[1:] - np.eye(3)).reshape(-1)
            verts = verts + np.einsum("vck,k->vc", self.posedirs, pf)  # (rest-pose correctives, SMPL order)
        return verts, posed_joints, blend[:, :, :3]


def rot(axis, deg):
    axis = np.asarray(axis, np.float64)
    axis = axis / np.linalg.norm(axis)
    a = np.radians(deg)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(a) * k + (1 - np.cos(a)) * (k @ k)


X, Y, Z = (1, 0, 0), (0, 1, 0), (0, 0, 1)


def walking_frames():
    """Local joint rotations (SMPL convention: axes of the rest pose, +X = body's left, +Y up, +Z forward)."""
    frames = []
    for name, hip_l, hip_r, knee_l, knee_r, sh_l, sh_r in (
        ("left heel strike", 30, -30, 5, 60, -20, 20),
        ("right heel strike", -30, 30, 60, 5, 20, -20),
        ("left swing", 30, 0, 60, 10, -10, 10),
        ("right swing", 0, 30, 10, 60, 10, -10),
    ):
        R = np.tile(np.eye(3), (24, 1, 1))
        R[J["left_hip"]] = rot(X, -hip_l)      # flexion: thigh forward (+Z)
        R[J["right_hip"]] = rot(X, -hip_r)
        R[J["left_knee"]] = rot(X, knee_l)     # flexion: shank backward
        R[J["right_knee"]] = rot(X, knee_r)
        # arms down by the sides (70 deg from the T-pose), swinging against the legs
        R[J["left_shoulder"]] = rot(X, -sh_l) @ rot(Z, -70)
        R[J["right_shoulder"]] = rot(X, -sh_r) @ rot(Z, 70)
        R[J["left_elbow"]] = rot(Y, -90)       # flexion: forearm forward (elbow crease faces +Z at rest)
        R[J["right_elbow"]] = rot(Y, 90)
        frames.append((f"{name}: hips {hip_l:+d}/{hip_r:+d}, knees {knee_l}/{knee_r}, elbows 90", R))
    return frames


# ---- geometry ---------------------------------------------------------------------------------------------
def face_normals(v, f):
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    return n / (np.linalg.norm(n, axis=1, keepdims=True) + 1e-300)


def winding_numbers(v, f, points):
    """Generalised winding number of each point (1 inside a closed outward mesh, 0 outside)."""
    out = []
    for p in points:
        a, b, c = (v[f[:, k]] - p for k in range(3))
        la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
        num = np.einsum("ij,ij->i", a, np.cross(b, c))
        den = la * lb * lc + np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", a, c) * lb \
            + np.einsum("ij,ij->i", b, c) * la
        out.append(np.sum(2 * np.arctan2(num, den)) / (4 * np.pi))
    return np.array(out)


def self_intersections(v, f, chunk=200_000):
    """Pairs of non-adjacent triangles that cross (a segment of one passes through the other's interior)."""
    from scipy.spatial import cKDTree

    tri = v[f]
    c = tri.mean(1)
    r = np.linalg.norm(tri - c[:, None], axis=2).max(1)
    pairs = cKDTree(c).query_pairs(2 * r.max() + 1e-9, output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    keep = np.linalg.norm(c[i] - c[j], axis=1) <= r[i] + r[j]
    i, j = i[keep], j[keep]
    lo, hi = tri.min(1), tri.max(1)
    keep = np.all((lo[i] <= hi[j]) & (lo[j] <= hi[i]), axis=1)
    i, j = i[keep], j[keep]
    shared = (f[i][:, :, None] == f[j][:, None, :]).any((1, 2))
    i, j = i[~shared], j[~shared]
    hits = np.zeros(len(i), bool)
    for s in range(0, len(i), chunk):
        a, b = tri[i[s:s + chunk]], tri[j[s:s + chunk]]
        hit = np.zeros(len(a), bool)
        for P, Q in ((a, b), (b, a)):
            for e in range(3):
                hit |= _segment_hits_triangle(P[:, e], P[:, (e + 1) % 3], Q)
        hits[s:s + chunk] = hit
    return np.stack([i[hits], j[hits]], 1), len(i)


def _segment_hits_triangle(p, q, t, eps=1e-9):
    """Moller-Trumbore, segment p->q against triangles t (N,3,3); strict interior hits only."""
    d = q - p
    e1, e2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    h = np.cross(d, e2)
    det = np.sum(e1 * h, 1)
    ok = np.abs(det) > 1e-15
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = p - t[:, 0]
    u = inv * np.sum(s * h, 1)
    qv = np.cross(s, e1)
    w = inv * np.sum(d * qv, 1)
    tt = inv * np.sum(e2 * qv, 1)
    return ok & (u > eps) & (w > eps) & (u + w < 1 - eps) & (tt > eps) & (tt < 1 - eps)


def measurements(v, j):
    def dist(a, b):
        return float(np.linalg.norm(j[J[a]] - j[J[b]]))

    out = {"height": float(v[:, 1].max() - v[:, 1].min())}
    for side in ("left", "right"):
        out[f"upper_arm_{side[0]}"] = dist(f"{side}_shoulder", f"{side}_elbow")
        out[f"forearm_{side[0]}"] = dist(f"{side}_elbow", f"{side}_wrist")
        out[f"thigh_{side[0]}"] = dist(f"{side}_hip", f"{side}_knee")
        out[f"shank_{side[0]}"] = dist(f"{side}_knee", f"{side}_ankle")
    out["shoulder_width"] = dist("left_shoulder", "right_shoulder")
    out["hip_width"] = dist("left_hip", "right_hip")
    out["pelvis_above_sole"] = float(j[0, 1] - v[:, 1].min())
    out["volume_m3"] = 0.0
    return out


def in_range(m):
    bad = []
    for key, value in m.items():
        base = key.rsplit("_", 1)[0] if key.endswith(("_l", "_r")) else key
        if base in RANGES:
            lo, hi = RANGES[base]
            if not lo <= value <= hi:
                bad.append(f"{key}={value:.3f} not in [{lo}, {hi}]")
    return bad


# ---- drawing ----------------------------------------------------------------------------------------------
def draw(ax, v, f, yaw_deg=0.0, color=(0.85, 0.72, 0.60), title=None, joints=None):
    """Orthographic, painter's algorithm, lambert shading. yaw 0: seen from the front (+Z), 90: from the left."""
    from matplotlib.collections import PolyCollection

    R = rot(Y, -yaw_deg)
    p = v @ R.T
    jp = joints @ R.T if joints is not None else None
    tri = p[f]
    n = face_normals(p, f)
    light = np.array([0.35, 0.55, 1.0])
    light /= np.linalg.norm(light)
    shade = 0.25 + 0.75 * np.clip(n @ light, 0, 1)
    vis = n[:, 2] > 0
    order = np.argsort(tri[:, :, 2].mean(1))
    order = order[vis[order]]
    cols = np.clip(np.array(color)[None] * shade[order, None], 0, 1)
    ax.add_collection(PolyCollection(tri[order][:, :, :2], facecolors=cols, edgecolors=cols, linewidths=0.2))
    if jp is not None:
        ax.plot(jp[:, 0], jp[:, 1], "o", color=(0.8, 0.1, 0.1), ms=2.5)
    ax.set_xlim(-1.0, 1.0)
    ax.set_ylim(-1.05, 0.95)
    ax.set_aspect("equal")
    ax.axis("off")
    if title:
        ax.set_title(title, fontsize=8)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("model", nargs="?", type=Path, default=DEFAULT_MODEL)
    ap.add_argument("--image", type=Path, default=DEFAULT_IMAGE)
    ap.add_argument("--no-image", action="store_true")
    args = ap.parse_args(argv)
    import trimesh

    print(f"model: {args.model} ({args.model.stat().st_size / 1e6:.2f} MB)")
    m = Model(args.model)
    r = m.raw
    V, F, B = m.v_template.shape[0], m.f.shape[0], m.shapedirs.shape[2]
    print(f"  {V} vertices, {F} faces, {B} shape components, gender {r['gender']}")

    # layout
    problems = []
    want = {"v_template": (V, 3), "f": (F, 3), "shapedirs": (V, 3, B), "posedirs": (V, 3, 207),
            "J_regressor": (24, V), "weights": (V, 24), "kintree_table": (2, 24), "joint_names": (24,)}
    for k, shp in want.items():
        if k not in r or r[k].shape != shp:
            problems.append(f"{k} {r[k].shape if k in r else 'missing'} != {shp}")
    for k in ("provenance", "licence", "gender"):
        if k not in r or r[k].dtype.kind != "U":
            problems.append(f"{k} missing or not a string")
    if B < 10:
        problems.append("fewer than 10 shape components")
    if tuple(m.parents) != PARENTS or list(r["kintree_table"][1]) != list(range(24)):
        problems.append(f"kintree_table {r['kintree_table'].tolist()}")
    if int(r["kintree_table"][0, 0]) not in (-1, 4294967295):
        problems.append("root parent is not -1 / 4294967295")
    if tuple(str(x) for x in r["joint_names"]) != JOINT_NAMES:
        problems.append("joint_names differ from SMPL's")
    if m.f.min() < 0 or m.f.max() >= V:
        problems.append("face indices out of range")
    if m.weights.min() < 0 or np.abs(m.weights.sum(1) - 1).max() > 1e-6:
        problems.append("weights rows not non-negative / summing to 1")
    if m.J_regressor.min() < 0 or np.abs(m.J_regressor.sum(1) - 1).max() > 1e-6:
        problems.append("J_regressor rows not non-negative / summing to 1")
    nnz = (m.J_regressor > 1e-6).sum(1)
    _, j0 = m.shaped()
    report("layout", not problems, "; ".join(problems) or
           f"SMPL keys and shapes; J_regressor {nnz.min()}-{nnz.max()} vertices per joint; "
           f"pelvis joint at ({j0[0, 0]:+.3f}, {j0[0, 1]:+.3f}, {j0[0, 2]:+.3f}) m; "
           f"posedirs all zero: {not np.any(m.posedirs)}")

    # mesh
    v0, j0 = m.shaped()
    tm = trimesh.Trimesh(v0, m.f, process=False)
    comps = len(trimesh.graph.connected_components(tm.edges, nodes=np.arange(V)))
    edges = np.sort(tm.edges, axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    ok = tm.is_watertight and tm.is_winding_consistent and tm.volume > 0 and comps == 1 and counts.max() == 2
    report("mesh", ok, f"watertight {tm.is_watertight}, winding consistent {tm.is_winding_consistent}, "
           f"volume {tm.volume:.4f} m^3 (~{tm.volume * 985:.0f} kg at 985 kg/m^3), {comps} component(s), "
           f"edges shared by 2 faces: all {counts.max() == 2 and counts.min() == 2}, "
           f"Euler characteristic {V - len(counts) + F}")

    # self-intersections at rest
    shapes = [("mean", np.zeros(B))]
    for k in range(4):
        for s in (-2, 2):
            b = np.zeros(B)
            b[k] = s
            shapes.append((f"beta{k + 1}={s:+d}", b))
    lines, all_ok = [], True
    for label, b in shapes:
        v, _ = m.shaped(b)
        hits, tested = self_intersections(v, m.f)
        lines.append(f"{label}: {len(hits)} crossing pairs of {tested} tested")
        if label == "mean":
            all_ok &= len(hits) == 0
            mean_hits = hits
    report("intersect", all_ok, "; ".join(lines) + " (pass/fail on the mean shape)")
    if len(mean_hits):
        dom = m.weights.argmax(1)
        names = sorted({JOINT_NAMES[dom[m.f[t, 0]]] for t in mean_hits.ravel()})
        print(f"    crossing faces are skinned to: {', '.join(names)}")

    # joints inside the body
    lines, outside = [], []
    for label, b in [("mean", np.zeros(B))] + [(f"beta{k + 1}={s:+d}", np.eye(B)[k] * s)
                                                for k in range(4) for s in (-2, 2)]:
        v, j = m.shaped(b)
        wn = winding_numbers(v, m.f, j)
        outside += [f"{label}: {JOINT_NAMES[i]} (winding {w:.2f})" for i, w in enumerate(wn) if w < 0.5]
        if label == "mean":
            tree_d = np.min(np.linalg.norm(v[None] - j[:, None], axis=2), 1)
            lines.append("depth under the surface at the mean: " + ", ".join(
                f"{n} {100 * d:.1f}" for n, d in zip(JOINT_NAMES, tree_d)) + " cm")
    report("joints", not outside, "; ".join(outside) or
           "all 24 joints inside the body for the mean and +-2 on the first four components; " + lines[0])

    # proportions
    rows = []
    bad_all = []
    for label, b in [("mean", np.zeros(B))] + [
            (f"beta{k + 1}={s:+d}", np.eye(B)[k] * s) for k in range(4) for s in (-2, 2)]:
        v, j = m.shaped(b)
        meas = measurements(v, j)
        meas["volume_m3"] = float(trimesh.Trimesh(v, m.f, process=False).volume)
        rows.append((label, meas))
        bad_all += [f"{label}: {x}" for x in in_range(meas)]
    cols = ["height", "upper_arm_l", "forearm_l", "thigh_l", "shank_l", "shoulder_width", "hip_width",
            "pelvis_above_sole", "volume_m3"]
    print("    " + f"{'shape':<10}" + "".join(f"{c:>18}" for c in cols))
    for label, meas in rows:
        print("    " + f"{label:<10}" + "".join(f"{meas[c]:>18.3f}" for c in cols))
    sym = max(abs(meas[f"{a}_l"] - meas[f"{a}_r"]) for _, meas in rows
              for a in ("upper_arm", "forearm", "thigh", "shank"))
    report("proportions", not bad_all, "; ".join(bad_all) or
           f"mean height {rows[0][1]['height']:.3f} m; all within adult ranges {RANGES}; "
           f"left-right difference at most {sym * 1000:.2f} mm")

    # posing
    n_rest = face_normals(v0, m.f)
    frames = walking_frames()
    posed = []
    worst = 0.0
    lines = []
    dom = m.weights.argmax(1)
    for label, R in frames:
        v, jp, blend = m.pose(v0, j0, R)
        n = face_normals(v, m.f)
        M = blend[m.f].mean(1)  # per-face blended linear part of the skinning
        carried = np.einsum("fij,fj->fi", np.linalg.inv(np.swapaxes(M, 1, 2)), n_rest)  # normals go with M^-T
        flipped = np.einsum("fi,fi->f", n, carried) < 0
        frac = flipped.mean()
        worst = max(worst, frac)
        where = ""
        if flipped.any():
            js, cnt = np.unique(dom[m.f[flipped, 0]], return_counts=True)
            where = " at " + ", ".join(f"{JOINT_NAMES[a]} {c}" for a, c in zip(js, cnt))
        hits, _ = self_intersections(v, m.f)
        lines.append(f"{label}: {flipped.sum()} inverted faces ({100 * frac:.3f}%){where}; "
                     f"{len(hits)} crossing face pairs")
        posed.append((label, v, jp))
    for k_sign in (-2, 2):
        vb, jb = m.shaped(np.eye(B)[0] * k_sign)
        nb = face_normals(vb, m.f)
        counts = []
        for label, R in frames:
            v, _, blend = m.pose(vb, jb, R)
            M = blend[m.f].mean(1)
            carried = np.einsum("fij,fj->fi", np.linalg.inv(np.swapaxes(M, 1, 2)), nb)
            frac = (np.einsum("fi,fi->f", face_normals(v, m.f), carried) < 0).mean()
            worst = max(worst, frac)
            counts.append(f"{100 * frac:.3f}%")
        lines.append(f"shape component 1 = {k_sign:+d}, same four frames: inverted faces {', '.join(counts)}")
    for line in lines:
        print("    " + line)
    report("posing", worst <= 1e-3, f"worst inverted-face fraction {100 * worst:.3f}% (limit 0.1%); "
           "self-crossings while posed are reported, not judged (plain LBS, no correctives)")

    if not args.no_image:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axs = plt.subplots(2, 4, figsize=(16, 9.5))
        vm, jm = m.shaped()
        draw(axs[0, 0], vm, m.f, 0, title="rest (mean shape), front", joints=jm)
        draw(axs[0, 1], vm, m.f, 90, title="rest, from the left", joints=jm)
        for ax, s in zip(axs[0, 2:], (-2, 2)):
            vb, jb = m.shaped(np.eye(B)[0] * s)
            draw(ax, vb, m.f, 0, title=f"shape component 1 = {s:+d}", color=(0.70, 0.75, 0.85))
        for ax, (label, v, jp) in zip(axs[1], posed):
            draw(ax, v, m.f, 60, title=label.split(":")[0] + " (seen from front-left)", joints=jp)
        fig.suptitle("HiSC4D open body model (from anny / MakeHuman CC0) - SMPL layout, 24 joints", fontsize=11)
        fig.tight_layout()
        args.image.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(args.image, dpi=80)
        print(f"image: {args.image}")

    failed = [n for n, ok, _ in results if not ok]
    print(f"{len(results) - len(failed)} passed, {len(failed)} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

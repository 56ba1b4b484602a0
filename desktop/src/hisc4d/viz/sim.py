"""Scan frames of a simulated capture in the world, with both ground-truth bodies (`hisc4d sim-render`).

A visualisation of the simulation, so it reads the ground truth (gt.npz): each column's points go into the world
with the true LiDAR pose at that column's firing time. The picture is a perspective view from above and behind
the wearer, rendered by ray casting the two body meshes (Open3D, headless) and splatting the decoded points into
the same depth buffer.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import open3d as o3d  # noqa: E402
import torch  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from hisc4d.body.layer import BodyModel  # noqa: E402
from hisc4d.errors import file_error  # noqa: E402
from hisc4d.io.ouster.frames import LidarFrame  # noqa: E402
from hisc4d.io.ouster.source import iter_decode, lcm_metadata  # noqa: E402
from hisc4d.io.ouster.xyz import cartesian, make_xyz_lut  # noqa: E402
from hisc4d.sim.capture import person_pose_function  # noqa: E402

PANEL_PX = (900, 640)  # width, height of one frame's view
FOV_DEG = 60.0
CUT_ABOVE_SENSOR_M = 0.8  # ceilings and upper walls would hide the people from an elevated view
KEEP_WITHIN_M = 25.0      # horizontal distance from the sensor
VIEW_OFF_AXIS_DEG = 50.0  # the camera's bearing from straight behind the wearer
BODY_COLOURS = {"wearer": (0.35, 0.55, 0.85), "second": (0.95, 0.6, 0.2)}
SECOND_POINTS = (0.85, 0.0, 0.55)
WEARER_POINTS = (0.0, 0.0, 0.0)


@dataclass
class Camera:
    world_T_camera: np.ndarray  # (4, 4): camera +Z forward, +X right, +Y down
    fx: float
    width: int
    height: int

    def rays(self) -> np.ndarray:
        """(H*W, 6) world rays with camera-frame z = 1, so a hit distance is the pixel's depth."""
        v, u = np.mgrid[0 : self.height, 0 : self.width]
        d = np.stack([(u + 0.5 - self.width / 2) / self.fx, (v + 0.5 - self.height / 2) / self.fx,
                      np.ones(u.shape)], axis=-1).reshape(-1, 3)
        d = d @ self.world_T_camera[:3, :3].T
        return np.hstack([np.broadcast_to(self.world_T_camera[:3, 3], d.shape), d])

    def project(self, world: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pixel (column, row) and depth of world points; points behind the camera get depth <= 0."""
        cam = (world - self.world_T_camera[:3, 3]) @ self.world_T_camera[:3, :3]
        z = cam[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.floor(cam[:, 0] / z * self.fx + self.width / 2).astype(np.int64, copy=False)
            v = np.floor(cam[:, 1] / z * self.fx + self.height / 2).astype(np.int64, copy=False)
        return u, v, z


def look_at(eye: np.ndarray, target: np.ndarray, width: int, height: int, fov_deg: float = FOV_DEG) -> Camera:
    forward = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    t = np.eye(4)
    t[:3, 0], t[:3, 1], t[:3, 2], t[:3, 3] = right, down, forward, eye
    return Camera(t, width / 2 / np.tan(np.radians(fov_deg) / 2), width, height)


def view_behind_wearer(wearer: np.ndarray, second: np.ndarray, heading: np.ndarray, width: int,
                       height: int) -> Camera:
    """From above, behind the wearer and off to the side (so that neither body hides the other), looking at the
    pair (along the wearer's heading when they are far apart)."""
    gap = second[:2] - wearer[:2]
    sep = float(np.linalg.norm(gap))
    if 0.5 < sep < 12.0:
        direction, target = gap / sep, (wearer + second) / 2
    else:
        direction = heading[:2] / max(np.linalg.norm(heading[:2]), 1e-9)
        target = wearer + np.r_[3.0 * direction, 0.0]
        sep = 6.0
    back = max(5.0, 0.8 * sep + 4.0)
    side = np.array([-direction[1], direction[0]])
    yaw = np.radians(VIEW_OFF_AXIS_DEG)
    eye = target + np.r_[back * (-np.cos(yaw) * direction + np.sin(yaw) * side), 0.75 * back]
    return look_at(eye, target - np.array([0.0, 0.0, 0.6]), width, height)


@dataclass
class ScanView:
    """One frame's points in the world and the two bodies it saw."""

    time_s: float
    frame_id: int
    points: np.ndarray         # (N, 3) world, returns only
    second: np.ndarray         # (N,) bool: on the second person (gt)
    wearer: np.ndarray         # (N,) bool: on the wearer's own body (gt)
    bodies: dict[str, np.ndarray]  # name -> (V, 3) posed vertices
    sensor_T: np.ndarray       # (4, 4) sensor pose at the frame's middle column


def pick_frames(gt, count: int) -> list[int]:
    """`count` frames spread over the capture, each the one in its stretch where the second person shows most."""
    counts = gt["second_visible_counts"]
    edges = np.linspace(0, len(counts), count + 1).astype(int)
    return [int(a + np.argmax(counts[a:b])) for a, b in zip(edges[:-1], edges[1:]) if b > a]


def _pixels(gt, key: str, k: int) -> np.ndarray:
    counts = gt[f"{key}_visible_counts"]
    start = int(counts[:k].sum())
    return gt[f"{key}_visible_pixels"][start : start + counts[k]]


def load_views(capture_dir: str | Path, frame_indices: list[int], body: BodyModel) -> list[ScanView]:
    """Decode the wanted frames (by position in the capture) from DIR/capture.lcm with this project's decoder."""
    d = Path(capture_dir)
    log, gt_path = d / "capture.lcm", d / "gt.npz"
    for p in (log, gt_path):
        if not p.is_file():
            raise file_error(p, "missing: not a simulated capture folder (hisc4d sim -o DIR)")
    gt = np.load(gt_path)
    info = lcm_metadata(log)
    lut = make_xyz_lut(info)
    pose_at = person_pose_function(gt["times_s"], gt["world_T_lidar_100hz"])
    wanted = sorted(set(frame_indices))
    views: dict[int, ScanView] = {}
    position = 0
    frames = (f for f in iter_decode(log, info) if isinstance(f, LidarFrame))
    for frame in frames:
        if position in wanted:
            if frame.frame_id != int(gt["frame_id"][position]):
                raise file_error(log, f"frame {position} has id {frame.frame_id}, gt.npz says "
                                      f"{int(gt['frame_id'][position])}")
            views[position] = _view(gt, frame, position, lut, pose_at, body)
            if len(views) == len(wanted):
                break
        position += 1
    frames.close()
    missing = [k for k in wanted if k not in views]
    if missing:
        raise file_error(log, f"holds {position} frames; frame {missing[0]} was asked for")
    return [views[k] for k in frame_indices]


def _view(gt, frame: LidarFrame, k: int, lut, pose_at, body: BodyModel) -> ScanView:
    h, w = frame.range.shape
    column_times = gt["frame_column_times_s"][k]
    poses = pose_at(column_times)
    xyz = cartesian(frame.range, lut)
    world = np.einsum("wij,hwj->hwi", poses[:, :3, :3], xyz) + poses[:, :3, 3]
    hit = (frame.range > 0).ravel()
    t_mid = float(column_times[len(column_times) // 2])
    # The bodies as the simulator cast against them: posed once per frame, at its middle column's 100 Hz sample.
    i = int(np.clip(np.searchsorted(gt["times_s"], t_mid), 0, len(gt["times_s"]) - 1))
    bodies = {}
    with torch.no_grad():
        for who in ("wearer", "second"):
            out = body(torch.as_tensor(gt[f"{who}_poses"][i : i + 1], dtype=torch.float32),
                       torch.as_tensor(gt[f"{who}_betas"], dtype=torch.float32),
                       torch.as_tensor(gt[f"{who}_trans"][i : i + 1], dtype=torch.float32))
            v = out.vertices[0]
            if who == "second":
                v = v + float(gt["second_clothing_offset_m"]) * out.vertex_normals[0]
            bodies[who] = v.numpy().astype(np.float64)
    flags = {}
    for who in ("second", "wearer"):
        f = np.zeros(h * w, bool)
        if f"{who}_visible_pixels" in gt.files:
            f[_pixels(gt, who, k)] = True
        else:  # a capture of an older hisc4d sim: the returns on the wearer's body surface
            f = _near_mesh(world.reshape(-1, 3), bodies[who], body.faces.numpy(), 0.03) & hit
        flags[who] = f
    return ScanView(t_mid, frame.frame_id, world.reshape(-1, 3)[hit], flags["second"][hit], flags["wearer"][hit],
                    bodies, poses[w // 2])


def _near_mesh(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray, within_m: float) -> np.ndarray:
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(vertices.astype(np.float32)), o3d.core.Tensor(faces.astype(np.uint32)))
    return scene.compute_distance(o3d.core.Tensor(points.astype(np.float32))).numpy() < within_m


def render_view(view: ScanView, faces: np.ndarray, width: int, height: int) -> tuple[np.ndarray, dict]:
    """An RGB image (H, W, 3) of the view, and what it shows (counts, the height range of the colours)."""
    sensor = view.sensor_T[:3, 3]
    pelvis = {k: v.mean(axis=0) for k, v in view.bodies.items()}
    cam = view_behind_wearer(pelvis["wearer"], pelvis["second"], view.sensor_T[:3, 0], width, height)

    scene = o3d.t.geometry.RaycastingScene()
    names = list(view.bodies)
    for name in names:
        scene.add_triangles(o3d.core.Tensor(view.bodies[name].astype(np.float32)),
                            o3d.core.Tensor(faces.astype(np.uint32)))
    hits = scene.cast_rays(o3d.core.Tensor(cam.rays().astype(np.float32)))
    depth = hits["t_hit"].numpy().astype(np.float64)
    geometry = hits["geometry_ids"].numpy()
    normals = hits["primitive_normals"].numpy()
    rays = cam.rays()[:, 3:]
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    shade = 0.35 + 0.65 * np.abs(np.einsum("ij,ij->i", normals, rays))  # a headlight: lit where it faces us

    image = np.ones((height * width, 3))
    on_body = np.isfinite(depth)
    for g, name in enumerate(names):
        sel = on_body & (geometry == g)
        image[sel] = np.outer(shade[sel], BODY_COLOURS[name])

    # Points: crop what would hide the people, then nearest point per pixel, in front of the bodies' surface.
    keep = ((view.points[:, 2] < sensor[2] + CUT_ABOVE_SENSOR_M)
            & (np.linalg.norm(view.points[:, :2] - sensor[:2], axis=1) < KEEP_WITHIN_M))
    pts, second, wearer = view.points[keep], view.second[keep], view.wearer[keep]
    scene_z = pts[~(second | wearer), 2]
    z_lo, z_hi = (np.percentile(scene_z, [2, 98]) if len(scene_z) else (0.0, 1.0))
    colour = plt.get_cmap("turbo")(np.clip((pts[:, 2] - z_lo) / max(z_hi - z_lo, 1e-6), 0, 1))[:, :3]
    colour[second] = SECOND_POINTS
    colour[wearer] = WEARER_POINTS
    u, v, z = cam.project(pts)
    pix, pz, pc = [], [], []
    for du, dv in np.ndindex(2, 2):  # one pixel a point, 2 x 2 for the few on the wearer
        sel = wearer if (du or dv) else np.ones(len(u), bool)
        uu, vv = u[sel] + du, v[sel] + dv
        ok = (z[sel] > 0.1) & (uu >= 0) & (uu < width) & (vv >= 0) & (vv < height)
        pix.append((vv * width + uu)[ok])
        pz.append(z[sel][ok])
        pc.append(colour[sel][ok])
    pix, pz, pc = np.concatenate(pix), np.concatenate(pz), np.concatenate(pc)
    order = np.lexsort((pz, pix))
    first = np.ones(len(order), bool)
    first[1:] = pix[order][1:] != pix[order][:-1]
    nearest = order[first]
    # A point on a body lies within the noise of its surface: let it show on top of the mesh.
    visible = pz[nearest] < depth[pix[nearest]] + 0.05
    image[pix[nearest][visible]] = pc[nearest][visible]
    info = {"points": int(keep.sum()), "second": int(second.sum()), "wearer": int(wearer.sum()),
            "z_range": (float(z_lo), float(z_hi))}
    return image.reshape(height, width, 3), info


def plot_scan_views(views: list[ScanView], faces: np.ndarray, path: str | Path, title: str) -> None:
    width, height = PANEL_PX
    cols = min(len(views), 3)
    rows = int(np.ceil(len(views) / cols))
    fig = plt.figure(figsize=(cols * width / 100, rows * height / 100 + 0.9), dpi=100)
    grid = fig.add_gridspec(rows, cols, left=0.005, right=0.995, bottom=0.09, top=0.88, wspace=0.01, hspace=0.08)
    z_range = None
    for n, view in enumerate(views):
        image, info = render_view(view, faces, width, height)
        z_range = info["z_range"]
        ax = fig.add_subplot(grid[n // cols, n % cols])
        ax.imshow(image, interpolation="nearest")
        ax.set_axis_off()
        ax.set_title(f"t = {view.time_s:.1f} s, frame {view.frame_id}: {info['points']:,} points, "
                     f"{info['second']:,} on the second person, {info['wearer']:,} on the wearer", fontsize=9)
    fig.suptitle(title, fontsize=11)
    handles = [Patch(color=BODY_COLOURS["wearer"], label="wearer (ground-truth body)"),
               Patch(color=BODY_COLOURS["second"], label="second person (ground-truth body, clothed)"),
               Patch(color=SECOND_POINTS, label="LiDAR points on the second person"),
               Patch(color=WEARER_POINTS, label="LiDAR points on the wearer's own body")]
    fig.legend(handles=handles, loc="lower left", ncol=4, fontsize=9, frameon=False, bbox_to_anchor=(0.01, 0.0))
    bar = fig.add_axes((0.72, 0.035, 0.25, 0.018))
    mappable = plt.cm.ScalarMappable(cmap="turbo", norm=plt.Normalize(*z_range))
    fig.colorbar(mappable, cax=bar, orientation="horizontal", label="point height (m, world)")
    fig.savefig(path)
    plt.close(fig)


def render_capture(capture_dir: str | Path, out_png: str | Path, frames: int = 3) -> list[ScanView]:
    """The picture of `hisc4d sim-render`: `frames` scan frames of DIR in the world with both bodies."""
    d = Path(capture_dir)
    gt_path = d / "gt.npz"
    if not gt_path.is_file():
        raise file_error(gt_path, "missing: not a simulated capture folder (hisc4d sim -o DIR)")
    gt = np.load(gt_path)
    body = BodyModel.load(dtype=torch.float32)
    views = load_views(d, pick_frames(gt, frames), body)
    plot_scan_views(views, body.faces.numpy(), out_png,
                    f"simulated {gt['scene']} capture (seed {int(gt['seed'])}): scan frames in the world, each column "
                    f"placed with the true LiDAR pose at its firing time\nviewed from above, behind the wearer and to "
                    f"the side; points more than {CUT_ABOVE_SENSOR_M} m above the sensor or {KEEP_WITHIN_M:.0f} m from "
                    f"it are left out")
    return views

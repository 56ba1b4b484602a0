"""Pictures of both bodies in the scene, frame by frame, without OpenGL: matplotlib scatter of the scene mesh's
vertices near the people, each body's vertices and the second person's LiDAR points, from above and from the side."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import open3d as o3d  # noqa: E402

from hisc4d.body.layer import BodyModel  # noqa: E402
from hisc4d.export.formats import points_world  # noqa: E402
from hisc4d.metrics.results import load_points, person_results  # noqa: E402
from hisc4d.track.second_person import posed  # noqa: E402

COLOURS = {"wearer": "tab:blue", "second": "tab:orange"}
AROUND_M = 3.0  # the scene drawn this far around the people


def render(out_dir: Path, dest: Path, frames: int = 6, method: str = "ours", body: BodyModel | None = None) \
        -> list[Path]:
    out_dir, dest = Path(out_dir), Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    body = body or BodyModel.load()
    people = {r.role: r for r in person_results(out_dir) if r.method == method}
    if not people:
        from hisc4d.errors import file_error
        raise file_error(out_dir / "persons", f"no {method} results to render")
    scene_path = out_dir / "scene_mesh.ply"
    scene = np.asarray(o3d.io.read_triangle_mesh(str(scene_path)).vertices) if scene_path.is_file() else None
    pts = load_points(out_dir, "second")
    world_pts = points_world(pts) if pts is not None else None
    n = min(len(r.poses) for r in people.values())
    paths = []
    for i in np.linspace(0, n - 1, frames).round().astype(int):
        fig, axes = plt.subplots(1, 2, figsize=(12, 5.5))
        centres = []
        bodies = {}
        for role, r in people.items():
            v, _ = posed(body, r.poses[i:i + 1], r.trans[i:i + 1], r.betas)
            bodies[role] = v[0][::4]
            centres.append(v[0].mean(0))
        c = np.mean(centres, 0)
        for ax, (a, b), title in zip(axes, ((0, 1), (0, 2)), ("from above (x, y)", "from the side (x, z)")):
            if scene is not None:
                near = scene[np.all(np.abs(scene[:, :2] - c[:2]) < AROUND_M, axis=1)][::3]
                ax.scatter(near[:, a], near[:, b], s=0.3, c="0.7")
            for role, v in bodies.items():
                ax.scatter(v[:, a], v[:, b], s=0.5, c=COLOURS.get(role, "k"), label=f"{role} ({method})")
            if world_pts is not None and i < len(world_pts) and len(world_pts[i]):
                ax.scatter(world_pts[i][:, a], world_pts[i][:, b], s=1.5, c="magenta", label="second's points")
            ax.set_aspect("equal")
            ax.set_xlim(c[a] - AROUND_M, c[a] + AROUND_M)
            ax.set_title(title)
        axes[1].set_ylim(c[2] - 1.5, c[2] + 2.0)
        axes[0].legend(loc="upper right", markerscale=8, fontsize=8)
        t = people[next(iter(people))].lidar_time_s[i]
        fig.suptitle(f"{out_dir.name}: frame {i}, LiDAR time {t:.2f} s")
        path = dest / f"frame_{i:05d}.png"
        fig.savefig(path, dpi=90)
        plt.close(fig)
        paths.append(path)
    return paths

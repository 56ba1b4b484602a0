"""Both people in the scene as a Rerun recording: the scene mesh and the LiDAR path once, then per LiDAR frame each
person's body mesh (one method) and the second person's points, on a `frame` timeline and the sensor clock."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import open3d as o3d

from hisc4d.body.layer import BodyModel
from hisc4d.capture.trajectory import read_tum
from hisc4d.errors import file_error
from hisc4d.export.formats import points_world
from hisc4d.metrics.results import load_points, person_results
from hisc4d.track.second_person import posed

COLOURS = {"wearer": (60, 120, 220), "second": (240, 140, 40)}
CHUNK = 100


def record(out_dir: Path, method: str = "ours", every: int = 1, save: Path | None = None,
           body: BodyModel | None = None) -> None:
    """Log OUT's results to Rerun: into `save` (an .rrd file, opened later by `rerun FILE`), else a viewer spawned."""
    import rerun as rr

    out_dir = Path(out_dir)
    people = {r.role: r for r in person_results(out_dir) if r.method == method}
    if not people:
        raise file_error(out_dir / "persons", f"no {method} results to view")
    body = body or BodyModel.load()
    rr.init("hisc4d", spawn=save is None)
    if save is not None:
        rr.save(str(save))
    rr.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    scene = out_dir / "scene_mesh.ply"
    if scene.is_file():
        m = o3d.io.read_triangle_mesh(str(scene))
        m.compute_vertex_normals()
        rr.log("world/scene", rr.Mesh3D(vertex_positions=np.asarray(m.vertices), triangle_indices=np.asarray(m.triangles),
                                        vertex_normals=np.asarray(m.vertex_normals)), static=True)
    traj = out_dir / "lidar_trajectory.tum"
    if traj.is_file():
        rr.log("world/lidar_path", rr.LineStrips3D([read_tum(traj).positions]), static=True)
    pts = load_points(out_dir, "second")
    world_pts = points_world(pts) if pts is not None else None
    faces = body.faces.numpy()
    n = min(len(r.poses) for r in people.values())
    frames = np.arange(0, n, every)
    for s in range(0, len(frames), CHUNK):
        chunk = frames[s:s + CHUNK]
        verts = {role: posed(body, r.poses[chunk], r.trans[chunk], r.betas)[0] for role, r in people.items()}
        for k, i in enumerate(chunk):
            rr.set_time("frame", sequence=int(i))
            rr.set_time("lidar_time", duration=float(people[next(iter(people))].lidar_time_s[i]))
            for role, v in verts.items():
                rr.log(f"world/{role}", rr.Mesh3D(vertex_positions=v[k], triangle_indices=faces,
                                                  albedo_factor=COLOURS.get(role, (200, 200, 200))))
            if world_pts is not None and i < len(world_pts):
                rr.log("world/second_points", rr.Points3D(world_pts[i], colors=(230, 0, 200), radii=0.01))
    if save is not None:
        rr.disconnect()  # flushes and closes the file

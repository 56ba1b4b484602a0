"""Procedural scenes of the paper's kinds (building, lobby, gym, campus, street) with a walkable route.

World frame: metres, Z up (gravity -Z), X/Y horizontal. A scene is one triangle mesh with a label per face, the
start spot (A-pose, facing a flat vertical marker 1-2 m ahead) and a route that visits the scene and returns to
the start. Layouts are fixed per kind; the seed moves the furniture, trees, ground noise and building heights.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hisc4d.errors import HiscError

SCENE_NAMES = ("building", "lobby", "gym", "campus", "street")
TARGET_FLOOR_AREA_M2 = {"building": 2400.0, "lobby": 200.0, "gym": 420.0, "campus": 2400.0, "street": 5600.0}
LABEL_NAMES = ("ground", "floor", "stairs", "ramp", "path", "wall", "ceiling", "furniture", "pole", "vegetation",
               "marker", "railing", "curb")
WALKABLE_LABELS = ("ground", "floor", "stairs", "ramp", "path")
RISER_M = 1.0 / 6.0
TREAD_M = 0.29
ROUTE_CLEARANCE_M = 0.5
_LABEL_CODE = {name: code for code, name in enumerate(LABEL_NAMES)}
# Placed obstacles keep this much more than the route clearance, so the tested 0.5 m holds with margin.
_PLACEMENT_MARGIN_M = 0.3
# Walk segments are split so no two route points are further apart than this (z follows uneven ground).
_ROUTE_STEP_M = 1.0
# Faces steeper than this are not floor candidates for floor_height.
_UPWARD_NZ = 0.2


@dataclass(frozen=True)
class StartSpot:
    position: np.ndarray  # (3,) on the floor
    yaw: float  # radians about +Z from +X: the direction the person faces (towards the marker)


@dataclass(frozen=True)
class Marker:
    point: np.ndarray  # (3,) centre of the marker face
    normal: np.ndarray  # (3,) unit, horizontal, pointing away from the marker towards the start
    width_m: float
    height_m: float


@dataclass(frozen=True)
class Route:
    points: np.ndarray  # (K,3) waypoints on the floor; first and last are the start spot
    segment_flags: tuple[str, ...]  # K-1 entries: "walk", "slope" or "stairs"


@dataclass(eq=False)
class Scene:
    name: str
    seed: int
    vertices: np.ndarray  # (N,3) float64
    faces: np.ndarray  # (M,3) int64, counter-clockwise seen from outside (normals outward, floors up)
    labels: np.ndarray  # (M,) uint8 codes into LABEL_NAMES
    floor_area_m2: float  # walkable upward faces, floor under walls and furniture included
    start: StartSpot
    marker: Marker
    route: Route
    _cache: dict = field(default_factory=dict, repr=False)

    def label_mask(self, *names: str) -> np.ndarray:
        unknown = [n for n in names if n not in _LABEL_CODE]
        if unknown:
            raise HiscError(f"unknown scene label(s) {unknown}; known: {', '.join(LABEL_NAMES)}")
        return np.isin(self.labels, [_LABEL_CODE[n] for n in names])

    @property
    def walkable_mask(self) -> np.ndarray:
        return self.label_mask(*WALKABLE_LABELS)

    def face_normals(self) -> np.ndarray:
        if "normals" not in self._cache:
            self._cache["normals"] = _unit_normals(self.vertices, self.faces)
        return self._cache["normals"]


def make_scene(name: str, seed: int) -> Scene:
    builders = {"building": _building, "lobby": _lobby, "gym": _gym, "campus": _campus, "street": _street}
    if name not in builders:
        raise HiscError(f"unknown scene {name!r}; choose one of {', '.join(SCENE_NAMES)}")
    return builders[name](np.random.default_rng([seed, SCENE_NAMES.index(name)]), seed)


# ---------------------------------------------------------------- queries


def raycasting_scene(scene: Scene):
    """Open3D raycasting scene of the whole mesh (float32), built once per Scene."""
    if "raycast" not in scene._cache:
        scene._cache["raycast"] = _o3d_scene(scene.vertices, scene.faces)
    return scene._cache["raycast"]


def floor_height(scene: Scene, points, search_up_m: float = 1.0) -> np.ndarray:
    """Floor z under each point: rays cast down onto the upward-facing surfaces; NaN off the floor.

    points (N,2) are searched from above the whole scene (the top storey in a building); points (N,3) from
    search_up_m above their own z, so a point on a lower storey finds its own floor. A ray that first lands on
    a table, a wall top or a bench gives NaN: that is not floor.
    """
    pts = np.asarray(points, dtype=np.float64)
    single = pts.ndim == 1
    pts = np.atleast_2d(pts)
    if pts.shape[1] not in (2, 3):
        raise HiscError(f"floor_height wants (N,2) or (N,3) points, got shape {pts.shape}")
    if "floor_rays" not in scene._cache:
        upward = np.flatnonzero(scene.face_normals()[:, 2] > _UPWARD_NZ)
        scene._cache["floor_rays"] = (_o3d_scene(scene.vertices, scene.faces[upward]), upward)
    rays_scene, upward = scene._cache["floor_rays"]
    top = scene.vertices[:, 2].max() + 1.0
    origin_z = np.full(len(pts), top) if pts.shape[1] == 2 else pts[:, 2] + search_up_m
    rays = np.zeros((len(pts), 6), np.float32)
    rays[:, 0:2] = pts[:, 0:2]
    rays[:, 2] = origin_z
    rays[:, 5] = -1.0
    t_hit, prim = _cast(rays_scene, rays)
    heights = np.full(len(pts), np.nan)
    hit = np.isfinite(t_hit)
    walkable = np.zeros(len(pts), bool)
    walkable[hit] = scene.walkable_mask[upward[prim[hit]]]
    heights[walkable] = origin_z[walkable] - t_hit[walkable]
    return heights[0] if single else heights


def write_ply(scene: Scene, path) -> None:
    """Binary little-endian PLY: double vertices, faces with a uchar `label` (codes listed in a comment)."""
    path = Path(path)
    header = "\n".join([
        "ply", "format binary_little_endian 1.0",
        f"comment hisc4d scene {scene.name} seed {scene.seed}",
        "comment labels " + " ".join(f"{i}={n}" for i, n in enumerate(LABEL_NAMES)),
        f"element vertex {len(scene.vertices)}",
        "property double x", "property double y", "property double z",
        f"element face {len(scene.faces)}",
        "property list uchar int vertex_indices", "property uchar label", "end_header", ""])
    face_rows = np.zeros(len(scene.faces), dtype=[("n", "u1"), ("v", "<i4", 3), ("label", "u1")])
    face_rows["n"] = 3
    face_rows["v"] = scene.faces
    face_rows["label"] = scene.labels
    with open(path, "wb") as out:
        out.write(header.encode("ascii"))
        out.write(scene.vertices.astype("<f8").tobytes())
        out.write(face_rows.tobytes())


_LABEL_COLOURS = {
    "ground": (0.55, 0.62, 0.45), "floor": (0.75, 0.72, 0.65), "stairs": (0.85, 0.55, 0.25),
    "ramp": (0.80, 0.65, 0.40), "path": (0.80, 0.78, 0.70), "wall": (0.45, 0.45, 0.50), "ceiling": (0.9, 0.9, 0.9),
    "furniture": (0.55, 0.35, 0.20), "pole": (0.15, 0.15, 0.15), "vegetation": (0.15, 0.50, 0.15),
    "marker": (0.90, 0.10, 0.60), "railing": (0.30, 0.30, 0.70), "curb": (0.65, 0.65, 0.65)}


def top_view_png(scene: Scene, path, extra_paths=()) -> None:
    """The scene from above (upward faces coloured by label, lighter when higher), its route and extra paths."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection

    upward = np.flatnonzero(scene.face_normals()[:, 2] > _UPWARD_NZ)
    tris = scene.vertices[scene.faces[upward]]
    order = np.argsort(tris[:, :, 2].max(axis=1))  # painter's order: the highest surface ends up on top
    tris, upward = tris[order], upward[order]
    z = tris[:, :, 2].mean(axis=1)
    shade = 0.65 + 0.35 * (z - z.min()) / max(np.ptp(z), 1e-9)
    base = np.array([_LABEL_COLOURS[n] for n in LABEL_NAMES])[scene.labels[upward]]
    colours = np.clip(base * shade[:, None], 0, 1)
    xmin, ymin = scene.vertices[:, :2].min(axis=0)
    xmax, ymax = scene.vertices[:, :2].max(axis=0)
    aspect = (ymax - ymin) / max(xmax - xmin, 1e-9)
    fig, ax = plt.subplots(figsize=(12, max(3.0, 12 * aspect)), dpi=100)
    ax.add_collection(PolyCollection(tris[:, :, :2], facecolors=colours, edgecolors=colours, linewidths=0.3))
    route = scene.route.points
    ax.plot(route[:, 0], route[:, 1], "--", color="k", lw=0.8, label="route")
    for i, extra in enumerate(extra_paths):
        xy = np.asarray(extra, dtype=np.float64)
        ax.plot(xy[:, 0], xy[:, 1], lw=1.2, label=f"path {i}")
    sx, sy = scene.start.position[:2]
    ax.plot([sx], [sy], "o", color="red", label="start")
    ax.arrow(sx, sy, math.cos(scene.start.yaw), math.sin(scene.start.yaw), width=0.08, color="red")
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymin, ymax)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{scene.name} (seed {scene.seed}): {scene.floor_area_m2:.0f} m² floor, {len(scene.faces)} faces")
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


# ---------------------------------------------------------------- mesh building


def _unit_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    tri = vertices[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)


def _o3d_scene(vertices: np.ndarray, faces: np.ndarray):
    import open3d as o3d
    rays_scene = o3d.t.geometry.RaycastingScene()
    rays_scene.add_triangles(o3d.core.Tensor(np.ascontiguousarray(vertices, np.float32)),
                             o3d.core.Tensor(np.ascontiguousarray(faces, np.uint32)))
    return rays_scene


def _cast(rays_scene, rays: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    import open3d as o3d
    result = rays_scene.cast_rays(o3d.core.Tensor(rays))
    return result["t_hit"].numpy(), result["primitive_ids"].numpy().astype(np.int64)


# Box corner i has x = bit 0, y = bit 1, z = bit 2; quads counter-clockwise seen from outside.
_BOX_QUADS = {"-z": (0, 2, 3, 1), "+z": (4, 5, 7, 6), "-y": (0, 1, 5, 4), "+y": (2, 6, 7, 3),
              "-x": (0, 4, 6, 2), "+x": (1, 3, 7, 5)}


class _MeshBuilder:
    def __init__(self):
        self._vertices: list[np.ndarray] = []
        self._faces: list[np.ndarray] = []
        self._labels: list[np.ndarray] = []
        self._count = 0

    def add(self, vertices, faces, label: str) -> None:
        vertices = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
        faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
        self._vertices.append(vertices)
        self._faces.append(faces + self._count)
        self._labels.append(np.full(len(faces), _LABEL_CODE[label], np.uint8))
        self._count += len(vertices)

    def quad(self, a, b, c, d, label: str) -> None:
        self.add([a, b, c, d], [[0, 1, 2], [0, 2, 3]], label)

    def box(self, lo, hi, label: str, bottom: bool = False) -> None:
        """Axis-aligned box; without its bottom where it stands on (or in) the floor."""
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        if np.any(hi <= lo):
            raise HiscError(f"internal: empty box {lo} {hi}")
        corners = np.array([[(hi if i & 1 else lo)[0], (hi if i & 2 else lo)[1], (hi if i & 4 else lo)[2]]
                            for i in range(8)])
        quads = [q for side, q in _BOX_QUADS.items() if bottom or side != "-z"]
        faces = [[q[0], q[1], q[2]] for q in quads] + [[q[0], q[2], q[3]] for q in quads]
        self.add(corners, faces, label)

    def grid(self, xs, ys, z_of, label: str, holes=(), down: bool = False, paths=()) -> None:
        """Height-field surface over the grid lines xs x ys, less the cells inside holes (x0, x1, y0, y1).

        Cells inside the rectangles of paths are labelled "path" instead of label.
        """
        xs, ys = np.asarray(xs, float), np.asarray(ys, float)
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        vertices = np.stack([gx, gy, z_of(gx, gy)], axis=-1).reshape(-1, 3)
        index = np.arange(len(xs) * len(ys)).reshape(len(xs), len(ys))
        cx, cy = np.meshgrid(0.5 * (xs[1:] + xs[:-1]), 0.5 * (ys[1:] + ys[:-1]), indexing="ij")
        keep = np.ones(cx.shape, bool)
        for x0, x1, y0, y1 in holes:
            keep &= ~((cx > x0) & (cx < x1) & (cy > y0) & (cy < y1))
        i, j = np.nonzero(keep)
        v00, v10, v11, v01 = index[i, j], index[i + 1, j], index[i + 1, j + 1], index[i, j + 1]
        faces = np.concatenate([np.stack([v00, v10, v11], 1), np.stack([v00, v11, v01], 1)])
        self.add(vertices, faces[:, ::-1] if down else faces, label)
        on_path = np.zeros(len(i), bool)
        for x0, x1, y0, y1 in paths:
            on_path |= (cx[i, j] > x0) & (cx[i, j] < x1) & (cy[i, j] > y0) & (cy[i, j] < y1)
        self._labels[-1][np.r_[on_path, on_path]] = _LABEL_CODE["path"]

    def cylinder(self, x, y, z0, z1, radius, label: str, segments: int = 12) -> None:
        angle = np.linspace(0, 2 * np.pi, segments, endpoint=False)
        ring = np.stack([x + radius * np.cos(angle), y + radius * np.sin(angle)], 1)
        vertices = np.concatenate([np.c_[ring, np.full(segments, z0)], np.c_[ring, np.full(segments, z1)],
                                   [[x, y, z1]]])
        i = np.arange(segments)
        j = (i + 1) % segments
        top = segments
        faces = np.concatenate([np.stack([i, j, top + j], 1), np.stack([i, top + j, top + i], 1),
                                np.stack([np.full(segments, 2 * segments), top + i, top + j], 1)])
        self.add(vertices, faces, label)

    def torus(self, centre, major_radius, minor_radius, label: str, segments=(16, 6)) -> None:
        u = np.linspace(0, 2 * np.pi, segments[0], endpoint=False)
        v = np.linspace(0, 2 * np.pi, segments[1], endpoint=False)
        uu, vv = np.meshgrid(u, v, indexing="ij")
        ring = major_radius + minor_radius * np.cos(vv)
        vertices = np.stack([ring * np.cos(uu), ring * np.sin(uu), minor_radius * np.sin(vv)], -1).reshape(-1, 3)
        a, b = np.meshgrid(np.arange(segments[0]), np.arange(segments[1]), indexing="ij")
        a1, b1 = (a + 1) % segments[0], (b + 1) % segments[1]
        idx = lambda p, q: (p * segments[1] + q).ravel()  # noqa: E731
        faces = np.concatenate([np.stack([idx(a, b), idx(a1, b), idx(a1, b1)], 1),
                                np.stack([idx(a, b), idx(a1, b1), idx(a, b1)], 1)])
        self.add(vertices + np.asarray(centre, float), faces, label)

    def crown(self, centre, radius, rng, label: str = "vegetation") -> None:
        """A lumpy ellipsoid: a tree crown or a shrub."""
        unit, faces = _icosphere()
        lumps = 1.0 + 0.15 * rng.uniform(-1.0, 1.0, len(unit))
        squash = np.array([1.0, 1.0, rng.uniform(0.75, 1.1)])
        self.add(np.asarray(centre, float) + unit * (radius * lumps)[:, None] * squash, faces, label)

    def build(self):
        return (np.concatenate(self._vertices), np.concatenate(self._faces), np.concatenate(self._labels))


_ICOSPHERE: list = []


def _icosphere():
    if not _ICOSPHERE:
        import trimesh
        sphere = trimesh.creation.icosphere(subdivisions=2)
        _ICOSPHERE.append((np.asarray(sphere.vertices, float), np.asarray(sphere.faces, np.int64)))
    return _ICOSPHERE[0]


def _axis(lo: float, hi: float, step: float, breaks=()) -> np.ndarray:
    """Grid lines from lo to hi about step apart, with the breaks (hole edges) on lines."""
    n = max(1, int(math.ceil((hi - lo) / step - 1e-9)))
    lines = np.concatenate([np.linspace(lo, hi, n + 1), [b for b in breaks if lo < b < hi]])
    return np.unique(np.round(lines, 9))


def _smoothstep(t):
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _ground_noise(rng, amplitude_m: float, flat_xy, flat_radius_m: float = 4.0):
    """Low smooth bumps (sum of long random waves), zero within flat_radius_m of flat_xy (the start spot)."""
    count = 6
    wavelength = rng.uniform(6.0, 25.0, count)
    direction = rng.uniform(0, 2 * np.pi, count)
    phase = rng.uniform(0, 2 * np.pi, count)
    weight = rng.uniform(0.5, 1.0, count)
    weight *= amplitude_m / weight.sum()
    kx, ky = 2 * np.pi / wavelength * np.cos(direction), 2 * np.pi / wavelength * np.sin(direction)

    def noise(x, y):
        x, y = np.asarray(x, float), np.asarray(y, float)
        value = sum(w * np.sin(a * x + b * y + p) for w, a, b, p in zip(weight, kx, ky, phase))
        distance = np.hypot(x - flat_xy[0], y - flat_xy[1])
        return value * _smoothstep((distance - flat_radius_m) / 4.0)

    return noise


# ---------------------------------------------------------------- route planning and placement


@dataclass(frozen=True)
class _Flight:
    """A straight flight: first riser at x_bottom, climbing along +X (direction 1) or -X (-1)."""
    x_bottom: float
    direction: int
    y0: float
    y1: float
    z0: float
    risers: int

    @property
    def x_top(self) -> float:
        return self.x_bottom + self.direction * (self.risers - 1) * TREAD_M

    @property
    def y_centre(self) -> float:
        return 0.5 * (self.y0 + self.y1)

    @property
    def z_top(self) -> float:
        return self.z0 + self.risers * RISER_M

    @property
    def hole(self) -> tuple[float, float, float, float]:
        """The opening the floor above the flight needs."""
        return (min(self.x_bottom, self.x_top), max(self.x_bottom, self.x_top), self.y0, self.y1)

    def tread_centres(self) -> np.ndarray:
        k = np.arange(self.risers - 1)
        x = self.x_bottom + self.direction * (k + 0.5) * TREAD_M
        return np.stack([x, np.full(len(k), self.y_centre), self.z0 + (k + 1) * RISER_M], 1)

    def add_to(self, mesh: _MeshBuilder) -> None:
        for k in range(self.risers - 1):
            xa = self.x_bottom + self.direction * k * TREAD_M
            xb = xa + self.direction * TREAD_M
            mesh.box((min(xa, xb), self.y0, self.z0), (max(xa, xb), self.y1, self.z0 + (k + 1) * RISER_M),
                     "stairs")
        # The last riser climbs from the top tread to the upper floor; it faces down the flight.
        x, lo, hi = self.x_top, self.z_top - RISER_M, self.z_top
        if self.direction > 0:
            mesh.quad((x, self.y0, lo), (x, self.y0, hi), (x, self.y1, hi), (x, self.y1, lo), "stairs")
        else:
            mesh.quad((x, self.y0, lo), (x, self.y1, lo), (x, self.y1, hi), (x, self.y0, hi), "stairs")


class _RoutePlan:
    """Waypoints with a design z (refined onto the mesh at the end) and a flag per segment."""

    def __init__(self, start_xyz):
        self.points = [np.asarray(start_xyz, float)]
        self.flags: list[str] = []

    def walk(self, xys, z_of) -> None:
        """Straight walks through xys, split into steps of at most _ROUTE_STEP_M, z from z_of(x, y)."""
        for x, y in xys:
            last = self.points[-1]
            n = max(1, int(math.ceil(math.hypot(x - last[0], y - last[1]) / _ROUTE_STEP_M)))
            for t in np.arange(1, n + 1) / n:
                px, py = last[0] + t * (x - last[0]), last[1] + t * (y - last[1])
                self.points.append(np.array([px, py, float(z_of(px, py))]))
                self.flags.append("walk")

    def stairs(self, flight: _Flight, up: bool) -> None:
        """From the foot (or head) of the flight, over every tread, to 0.5 m past its other end."""
        bottom = np.array([flight.x_bottom - flight.direction * 0.5, flight.y_centre, flight.z0])
        top = np.array([flight.x_top + flight.direction * 0.5, flight.y_centre, flight.z_top])
        chain = [bottom, *flight.tread_centres(), top]
        first, *rest = chain if up else chain[::-1]
        self.walk([first[:2]], lambda x, y: first[2])
        for p in rest:
            self.points.append(np.array(p, float))
            self.flags.append("stairs")

    def segments_near(self, z: float | None) -> tuple[np.ndarray, np.ndarray]:
        """The segments on the level of z (from 1 m below to 2.5 m above; all for None), as xy arrays."""
        pts = np.array(self.points)
        a, b = pts[:-1], pts[1:]
        if z is None:
            return a[:, :2], b[:, :2]
        near = (np.maximum(a[:, 2], b[:, 2]) > z - 1.0) & (np.minimum(a[:, 2], b[:, 2]) < z + 2.5)
        return a[near, :2], b[near, :2]


def _distance_to_segments(points, a: np.ndarray, b: np.ndarray) -> float:
    """Smallest distance from any of points (P,2) to any segment a[i]-b[i]."""
    if len(a) == 0:
        return np.inf
    p = np.atleast_2d(points)[:, None, :]
    ab = b - a
    t = np.clip(np.einsum("psj,sj->ps", p - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12), 0, 1)
    return float(np.min(np.linalg.norm(a + t[..., None] * ab - p, axis=-1)))


class _Placer:
    """Random axis-aligned footprints kept off the route (by the clearance plus a margin) and off each other."""

    def __init__(self, rng, plan: _RoutePlan, storeys: bool = False):
        self.rng = rng
        self.plan = plan
        self.storeys = storeys  # only then does a footprint's z pick the route segments (and others) it meets
        self.taken: list[tuple[float, float, float, float, float]] = []  # x, y, half x, half y, floor z

    def fits(self, x: float, y: float, half_x: float, half_y: float, z: float = 0.0) -> bool:
        a, b = self.plan.segments_near(z) if self.storeys else self.plan.segments_near(None)
        nx, ny = max(2, int(math.ceil(2 * half_x / 0.25)) + 1), max(2, int(math.ceil(2 * half_y / 0.25)) + 1)
        xs, ys = np.linspace(x - half_x, x + half_x, nx), np.linspace(y - half_y, y + half_y, ny)
        outline = np.concatenate([np.c_[xs, np.full(nx, y - half_y)], np.c_[xs, np.full(nx, y + half_y)],
                                  np.c_[np.full(ny, x - half_x), ys], np.c_[np.full(ny, x + half_x), ys]])
        if _distance_to_segments(outline, a, b) < ROUTE_CLEARANCE_M + _PLACEMENT_MARGIN_M:
            return False
        return all(abs(x - tx) >= half_x + thx + 0.1 or abs(y - ty) >= half_y + thy + 0.1
                   or (self.storeys and abs(z - tz) > 2.0) for tx, ty, thx, thy, tz in self.taken)

    def take(self, x: float, y: float, half_x: float, half_y: float, z: float = 0.0) -> bool:
        if not self.fits(x, y, half_x, half_y, z):
            return False
        self.taken.append((x, y, half_x, half_y, z))
        return True

    def scatter(self, count: int, region, half_x: float, half_y: float, z: float = 0.0, tries: int = 40) -> list:
        """Up to count footprints lying wholly inside region (x0, x1, y0, y1)."""
        x0, x1, y0, y1 = region
        spots = []
        for _ in range(count * tries):
            if len(spots) == count:
                break
            x = self.rng.uniform(x0 + half_x, max(x0 + half_x, x1 - half_x))
            y = self.rng.uniform(y0 + half_y, max(y0 + half_y, y1 - half_y))
            if self.take(x, y, half_x, half_y, z):
                spots.append((x, y))
        return spots


# ---------------------------------------------------------------- props


def _table(mesh: _MeshBuilder, x, y, z, size_x, size_y, height=0.75) -> None:
    top = 0.04
    mesh.box((x - size_x / 2, y - size_y / 2, z + height - top), (x + size_x / 2, y + size_y / 2, z + height),
             "furniture", bottom=True)
    for sx in (-1, 1):
        for sy in (-1, 1):
            lx, ly = x + sx * (size_x / 2 - 0.06), y + sy * (size_y / 2 - 0.06)
            mesh.box((lx - 0.03, ly - 0.03, z), (lx + 0.03, ly + 0.03, z + height - top), "furniture")


def _bench(mesh: _MeshBuilder, x, y, z, length, along_x: bool, sink=0.0) -> None:
    half = (length / 2, 0.22) if along_x else (0.22, length / 2)
    mesh.box((x - half[0], y - half[1], z - sink), (x + half[0], y + half[1], z + 0.45), "furniture")


def _tree(mesh: _MeshBuilder, rng, x, y, z, trunk_height=None, crown_radius=None) -> None:
    trunk_height = rng.uniform(2.3, 3.2) if trunk_height is None else trunk_height
    crown_radius = rng.uniform(1.2, 2.0) if crown_radius is None else crown_radius
    mesh.cylinder(x, y, z - 0.2, z + trunk_height + 0.4 * crown_radius, rng.uniform(0.12, 0.2), "vegetation", 8)
    # The crown's lowest lump stays above the trunk height: nothing hangs into head height.
    mesh.crown((x, y, z + trunk_height + crown_radius * 1.15 * 1.1), crown_radius, rng)


def _lamp(mesh: _MeshBuilder, x, y, z, height=4.5) -> None:
    mesh.cylinder(x, y, z - 0.2, z + height, 0.07, "pole", 10)
    mesh.box((x - 0.25, y - 0.12, z + height), (x + 0.25, y + 0.12, z + height + 0.15), "pole", bottom=True)


def _marker_panel(mesh: _MeshBuilder, wall_x, y_centre, z_floor, width=2.0, height=2.2) -> Marker:
    """A flat panel on a wall whose face is at x = wall_x, facing +X."""
    depth = 0.04
    mesh.box((wall_x - 0.01, y_centre - width / 2, z_floor + 0.2),
             (wall_x + depth, y_centre + width / 2, z_floor + 0.2 + height), "marker")
    return Marker(point=np.array([wall_x + depth, y_centre, z_floor + 0.2 + height / 2]),
                  normal=np.array([1.0, 0.0, 0.0]), width_m=width, height_m=height)


def _finish(name, seed, mesh: _MeshBuilder, plan: _RoutePlan, marker: Marker) -> Scene:
    vertices, faces, labels = mesh.build()
    if not np.all(np.isfinite(vertices)):
        raise HiscError(f"internal: scene {name} has non-finite vertices")
    normals = _unit_normals(vertices, faces)
    walkable = np.isin(labels, [_LABEL_CODE[n] for n in WALKABLE_LABELS])
    tri = vertices[faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    floor_area = float(area[walkable & (normals[:, 2] > 0.5)].sum())
    start_xyz = plan.points[0]
    yaw = math.atan2(-marker.normal[1], -marker.normal[0])
    scene = Scene(name=name, seed=seed, vertices=vertices, faces=faces, labels=labels, floor_area_m2=floor_area,
                  start=StartSpot(position=start_xyz.copy(), yaw=yaw), marker=marker,
                  route=Route(points=np.empty((0, 3)), segment_flags=()))
    scene._cache["normals"] = normals
    # Waypoints go onto the mesh itself (its triangles, not the analytic ground), searched from just above.
    design = np.array(plan.points)
    if np.linalg.norm(design[-1, :2] - design[0, :2]) > 1e-9:
        raise HiscError(f"internal: scene {name} route does not return to the start")
    z = floor_height(scene, design, search_up_m=0.5)
    bad = ~np.isfinite(z) | (np.abs(z - design[:, 2]) > 0.05)
    if np.any(bad):
        raise HiscError(f"internal: scene {name} route leaves the floor at {design[bad][:3].round(2).tolist()}")
    points = np.c_[design[:, :2], z]
    points[0] = points[-1] = np.r_[start_xyz[:2], z[0]]
    flags = list(plan.flags)
    run = np.linalg.norm(np.diff(points[:, :2], axis=0), axis=1)
    grade = np.abs(np.diff(points[:, 2])) / np.maximum(run, 1e-9)
    flags = ["slope" if f == "walk" and g > 0.04 else f for f, g in zip(flags, grade)]
    keep = np.r_[True, (run > 1e-6) | (np.abs(np.diff(points[:, 2])) > 1e-6)]
    flags = [f for f, k in zip(flags, keep[1:]) if k]
    scene.route = Route(points=points[keep], segment_flags=tuple(flags))
    scene.start = StartSpot(position=points[0].copy(), yaw=yaw)
    return scene


def _walls_x(mesh, y, x_from, x_to, z0, z1, doors=(), thickness=0.15, door_width=1.4, lintel_z=None):
    """A wall along X at y from x_from to x_to, with door openings centred at doors (lintels above)."""
    edges = [x_from]
    for d in sorted(doors):
        edges += [d - door_width / 2, d + door_width / 2]
    edges.append(x_to)
    for xa, xb in zip(edges[0::2], edges[1::2]):
        mesh.box((xa, y - thickness / 2, z0), (xb, y + thickness / 2, z1), "wall")
    for d in doors:
        if lintel_z is not None:
            mesh.box((d - door_width / 2, y - thickness / 2, lintel_z), (d + door_width / 2, y + thickness / 2, z1),
                     "wall", bottom=True)


def _walls_y(mesh, x, y_from, y_to, z0, z1, thickness=0.15):
    mesh.box((x - thickness / 2, y_from, z0), (x + thickness / 2, y_to, z1), "wall")


def _enclosure(mesh, x0, x1, y0, y1, z0, z1, thickness=0.25):
    """Outer walls standing outside the floor rectangle, so they take none of its area."""
    mesh.box((x0 - thickness, y0 - thickness, z0), (x1 + thickness, y0, z1), "wall")
    mesh.box((x0 - thickness, y1, z0), (x1 + thickness, y1 + thickness, z1), "wall")
    mesh.box((x0 - thickness, y0, z0), (x0, y1, z1), "wall")
    mesh.box((x1, y0, z0), (x1 + thickness, y1, z1), "wall")


def _flat(z):
    return lambda x, y: np.full(np.shape(x), float(z))


# ---------------------------------------------------------------- the scenes


def _building(rng, seed) -> Scene:
    """Three storeys of 40 m x 20 m: a stair hall (x < 9), a corridor along X, four rooms each side."""
    length, depth, storey, ceiling_gap = 40.0, 20.0, 3.0, 0.2
    hall_x, corridor = 9.0, (8.8, 11.2)
    room_width = (length - hall_x) / 4
    risers = int(round(storey / RISER_M))
    flight_a = _Flight(x_bottom=1.5, direction=1, y0=1.0, y1=2.6, z0=0.0, risers=risers)
    flight_b = _Flight(x_bottom=6.6, direction=-1, y0=3.2, y1=4.8, z0=storey, risers=risers)
    holes = {0: [], 1: [flight_a.hole], 2: [flight_b.hole]}
    door = [hall_x + room_width * (i + 0.5) for i in range(4)]
    mid_y = 0.5 * sum(corridor)
    mesh = _MeshBuilder()
    start = (1.6, 14.0, 0.0)
    marker = _marker_panel(mesh, 0.0, start[1], 0.0)

    plan = _RoutePlan(start)

    def visit_rooms(z, rooms):
        for i, north in rooms:
            plan.walk([(door[i], mid_y), (door[i], 15.6 if north else 4.4), (door[i], mid_y)], _flat(z))

    plan.walk([(4.5, mid_y)], _flat(0))
    visit_rooms(0, [(0, False), (3, True)])
    plan.walk([(4.5, mid_y), (0.8, 5.5)], _flat(0))
    plan.stairs(flight_a, up=True)
    plan.walk([(7.6, 2.4), (7.6, mid_y)], _flat(storey))
    visit_rooms(storey, [(1, False), (2, True)])
    plan.walk([(7.6, mid_y), (7.6, 4.0)], _flat(storey))
    plan.stairs(flight_b, up=True)
    plan.walk([(0.9, 4.0), (0.9, 5.5), (4.5, mid_y)], _flat(2 * storey))
    visit_rooms(2 * storey, [(0, False), (1, True)])
    plan.walk([(4.5, mid_y), (0.9, 5.5), (0.9, 4.0)], _flat(2 * storey))
    plan.stairs(flight_b, up=False)
    plan.walk([(7.6, 4.0), (7.6, 2.4)], _flat(storey))
    plan.stairs(flight_a, up=False)
    plan.walk([(0.8, 5.5), start[:2]], _flat(0))

    placer = _Placer(rng, plan, storeys=True)
    for level in range(3):
        z = level * storey
        z_top = z + storey - ceiling_gap
        xs = _axis(0, length, 1.0, [b for h in holes[level] for b in h[:2]])
        ys = _axis(0, depth, 1.0, [b for h in holes[level] for b in h[2:]])
        mesh.grid(xs, ys, _flat(z), "floor", holes=holes[level])
        upper = holes.get(level + 1, [])
        xs_c = _axis(0, length, 2.0, [b for h in upper for b in h[:2]])
        ys_c = _axis(0, depth, 2.0, [b for h in upper for b in h[2:]])
        mesh.grid(xs_c, ys_c, _flat(z_top), "ceiling", holes=upper, down=True)
        _walls_y(mesh, hall_x, 0.0, corridor[0], z, z_top)
        _walls_y(mesh, hall_x, corridor[1], depth, z, z_top)
        _walls_x(mesh, corridor[0], hall_x, length, z, z_top, doors=door, lintel_z=z + 2.2)
        _walls_x(mesh, corridor[1], hall_x, length, z, z_top, doors=door, lintel_z=z + 2.2)
        for i in range(1, 4):
            _walls_y(mesh, hall_x + i * room_width, 0.0, corridor[0] - 0.075, z, z_top)
            _walls_y(mesh, hall_x + i * room_width, corridor[1] + 0.075, depth, z, z_top)
        for i in range(4):
            for y0, y1 in ((0.0, corridor[0]), (corridor[1], depth)):
                region = (hall_x + i * room_width + 0.3, hall_x + (i + 1) * room_width - 0.3, y0 + 0.3, y1 - 0.3)
                for x, y in placer.scatter(int(rng.integers(2, 5)), region, 0.8, 0.4, z):
                    _table(mesh, x, y, z, 1.6, 0.8)
                for x, y in placer.scatter(int(rng.integers(2, 6)), region, 0.22, 0.22, z):
                    mesh.box((x - 0.22, y - 0.22, z), (x + 0.22, y + 0.22, z + 0.45), "furniture")
                for x, y in placer.scatter(1, region, 0.4, 0.2, z):
                    mesh.box((x - 0.4, y - 0.2, z), (x + 0.4, y + 0.2, z + rng.uniform(1.2, 2.0)), "furniture")
        for x, y in placer.scatter(2, (5.0, hall_x - 0.2, 12.0, depth - 0.2), 0.9, 0.22, z):
            _bench(mesh, x, y, z, 1.8, along_x=True)
        for flight, level_of_rail in ((flight_a, 1), (flight_b, 2)):
            if level_of_rail == level:
                _railing(mesh, flight, z)
    flight_a.add_to(mesh)
    flight_b.add_to(mesh)
    _enclosure(mesh, 0, length, 0, depth, 0.0, 3 * storey)
    return _finish("building", seed, mesh, plan, marker)


def _railing(mesh, flight: _Flight, z) -> None:
    """Rails round the floor opening above a flight: both long sides and the end over the flight's foot."""
    x0, x1, y0, y1 = flight.hole
    t, h = 0.05, 1.0
    mesh.box((x0, y0 - t, z), (x1, y0, z + h), "railing")
    mesh.box((x0, y1, z), (x1, y1 + t, z + h), "railing")
    if flight.direction > 0:
        mesh.box((x0 - t, y0 - t, z), (x0, y1 + t, z + h), "railing")
    else:
        mesh.box((x1, y0 - t, z), (x1 + t, y1 + t, z + h), "railing")


def _lobby(rng, seed) -> Scene:
    """16 m x 12.5 m hall with a raised seating platform (three steps up), columns, a desk, sofas, plants."""
    length, depth, height = 16.0, 12.5, 4.5
    platform_x, platform_z = 12.0, 0.5
    risers = int(round(platform_z / RISER_M))
    steps = _Flight(x_bottom=platform_x - (risers - 1) * TREAD_M, direction=1, y0=5.05, y1=7.45, z0=0.0,
                    risers=risers)
    mesh = _MeshBuilder()
    start = (1.6, 6.25, 0.0)
    marker = _marker_panel(mesh, 0.0, start[1], 0.0)
    plan = _RoutePlan(start)
    plan.walk([(3.0, 2.0), (8.0, 2.0), (10.5, steps.y_centre)], _flat(0))
    plan.stairs(steps, up=True)
    plan.walk([(14.5, steps.y_centre), (14.5, 10.5), (13.0, 10.5), (12.8, steps.y_centre)], _flat(platform_z))
    plan.stairs(steps, up=False)
    plan.walk([(8.0, 9.0), (3.0, 9.5), start[:2]], _flat(0))

    mesh.grid(_axis(0, platform_x, 1.0), _axis(0, depth, 1.0), _flat(0), "floor")
    mesh.grid(_axis(platform_x, length, 1.0), _axis(0, depth, 1.0), _flat(platform_z), "floor")
    # The platform's edge: plain wall beside the steps, the steps' own last riser between.
    mesh.quad((platform_x, 0, 0), (platform_x, 0, platform_z), (platform_x, steps.y0, platform_z),
              (platform_x, steps.y0, 0), "wall")
    mesh.quad((platform_x, steps.y1, 0), (platform_x, steps.y1, platform_z), (platform_x, depth, platform_z),
              (platform_x, depth, 0), "wall")
    steps.add_to(mesh)
    mesh.grid(_axis(0, length, 2.0), _axis(0, depth, 2.0), _flat(height), "ceiling", down=True)
    _enclosure(mesh, 0, length, 0, depth, 0.0, height)

    placer = _Placer(rng, plan)
    for x, y in ((6.0, 4.5), (6.0, 8.0)):
        placer.taken.append((x, y, 0.25, 0.25, 0.0))
        mesh.box((x - 0.25, y - 0.25, 0), (x + 0.25, y + 0.25, height), "wall")
    desk_x = rng.uniform(6.0, 8.0)
    placer.taken.append((desk_x + 1.5, 10.6, 1.5, 0.4, 0.0))
    mesh.box((desk_x, 10.2, 0), (desk_x + 3.0, 11.0, 1.1), "furniture")
    for x, y in placer.scatter(3, (platform_x + 0.3, length - 0.2, 0.2, depth - 0.2), 1.0, 0.45, platform_z):
        mesh.box((x - 1.0, y - 0.45, platform_z), (x + 1.0, y + 0.45, platform_z + 0.8), "furniture")
    for x, y in placer.scatter(3, (platform_x + 0.3, length - 0.2, 0.2, depth - 0.2), 0.4, 0.4, platform_z):
        _table(mesh, x, y, platform_z, 0.8, 0.8, height=0.5)
    for x, y in placer.scatter(6, (0.3, platform_x - 0.3, 0.3, depth - 0.3), 0.6, 0.6, 0.0):
        mesh.cylinder(x, y, 0, 0.5, 0.3, "furniture")
        mesh.crown((x, y, 1.1), rng.uniform(0.35, 0.5), rng)
    for x, y in placer.scatter(4, (0.3, platform_x - 0.3, 0.3, depth - 0.3), 0.9, 0.22, 0.0):
        _bench(mesh, x, y, 0.0, 1.8, along_x=True)
    return _finish("lobby", seed, mesh, plan, marker)


def _gym(rng, seed) -> Scene:
    """A 28 m x 15 m basketball court: hoops on poles at both ends, benches along the sides, 8 m hall."""
    length, depth, height = 28.0, 15.0, 8.0
    mesh = _MeshBuilder()
    start = (1.6, 3.0, 0.0)
    marker = _marker_panel(mesh, 0.0, start[1], 0.0)
    plan = _RoutePlan(start)
    plan.walk([(5.0, 2.0), (23.0, 2.0), (26.0, 4.0), (26.0, 11.0), (23.0, 13.0), (5.0, 13.0), (3.5, 10.0),
               (6.5, 7.5), (3.0, 5.0), start[:2]], _flat(0))

    mesh.grid(_axis(0, length, 1.0), _axis(0, depth, 1.0), _flat(0), "floor")
    mesh.grid(_axis(0, length, 2.0), _axis(0, depth, 2.0), _flat(height), "ceiling", down=True)
    _enclosure(mesh, 0, length, 0, depth, 0.0, height)
    placer = _Placer(rng, plan)
    for end in (0, 1):
        sign = 1 if end == 0 else -1
        pole_x = 0.6 if end == 0 else length - 0.6
        board_x = pole_x + sign * 1.0
        y = depth / 2
        placer.taken.append((pole_x, y, 0.3, 0.3, 0.0))
        mesh.box((pole_x - 0.3, y - 0.3, 0), (pole_x + 0.3, y + 0.3, 0.3), "pole")
        mesh.cylinder(pole_x, y, 0.3, 3.4, 0.1, "pole")
        mesh.box((min(pole_x, board_x), y - 0.06, 3.2), (max(pole_x, board_x), y + 0.06, 3.32), "pole",
                 bottom=True)
        mesh.box((min(board_x, board_x + sign * 0.05), y - 0.9, 2.9), (max(board_x, board_x + sign * 0.05),
                 y + 0.9, 3.95), "furniture", bottom=True)
        mesh.torus((board_x + sign * 0.28, y, 3.05), 0.23, 0.012, "pole")
    for y_band in ((0.1, 0.6), (depth - 0.6, depth - 0.1)):
        for x, y in placer.scatter(int(rng.integers(3, 6)), (3.0, length - 3.0, *y_band), 1.5, 0.22, 0.0):
            _bench(mesh, x, y, 0.0, 3.0, along_x=True)
    for x, y in placer.scatter(int(rng.integers(2, 4)), (3.0, length - 3.0, depth - 0.8, depth - 0.1), 0.5, 0.3):
        mesh.box((x - 0.5, y - 0.3, 0), (x + 0.5, y + 0.3, rng.uniform(0.8, 1.2)), "furniture")
    return _finish("gym", seed, mesh, plan, marker)


def _campus(rng, seed) -> Scene:
    """60 m x 40 m of campus: a loop of paths with curbs, a slope, lawns with trees, lamps, benches."""
    length, depth = 60.0, 40.0
    start = (1.6, 20.0)
    noise = _ground_noise(rng, 0.05, start)

    def ground(x, y):
        return 1.2 * _smoothstep((np.asarray(x) - 26.0) / 20.0) + noise(x, y)

    mesh = _MeshBuilder()
    paths = [(4.0, 56.0, 4.0, 8.0), (4.0, 56.0, 32.0, 36.0), (4.0, 8.0, 4.0, 36.0), (52.0, 56.0, 4.0, 36.0),
             (0.0, 4.0, 18.0, 22.0)]
    mesh.grid(_axis(0, length, 0.5), _axis(0, depth, 0.5), ground, "ground", paths=paths)
    marker = _marker_panel(mesh, 0.0, start[1], 0.0)
    plan = _RoutePlan((*start, 0.0))
    plan.walk([(6.0, 16.0), (6.0, 6.0), (54.0, 6.0), (54.0, 34.0), (30.0, 34.0), (30.0, 20.0), (20.0, 20.0),
               (20.0, 34.0), (6.0, 34.0), (6.0, 24.0), start], ground)
    placer = _Placer(rng, plan)

    def ground_span(x0, x1, y0, y1):
        gx, gy = np.meshgrid(np.linspace(x0, x1, 5), np.linspace(y0, y1, 5))
        z = ground(gx, gy)
        return float(z.min()), float(z.max())

    # Curbs on the outer edges of the south, east and north paths, in 2 m pieces that follow the ground.
    def curb(x0, x1, y0, y1):
        lo, hi = ground_span(x0, x1, y0, y1)
        mesh.box((x0, y0, lo - 0.1), (x1, y1, hi + 0.12), "curb")

    for x in np.arange(4.0, 56.0, 2.0):
        curb(x, x + 2.0, 3.85, 4.0)
        curb(x, x + 2.0, 36.0, 36.15)
    for y in np.arange(4.0, 36.0, 2.0):
        curb(56.0, 56.15, y, y + 2.0)
    for x in np.arange(10.0, 54.0, 12.0):
        for y in (8.9, 31.1):
            if placer.take(x, y, 0.3, 0.3):
                _lamp(mesh, x, y, float(ground(x, y)))
    for region, count in (((9.0, 51.0, 9.5, 30.5), 26), ((0.5, 59.5, 0.2, 3.6), 10), ((0.5, 59.5, 36.5, 39.8), 10),
                          ((56.5, 59.8, 4.0, 36.0), 5)):
        for x, y in placer.scatter(count, region, 0.6, 0.6):
            _tree(mesh, rng, x, y, float(ground(x, y)))
    for x, y in placer.scatter(6, (9.0, 51.0, 8.8, 9.6), 0.9, 0.22):
        _bench(mesh, x, y, float(ground(x, y)), 1.8, along_x=True, sink=0.1)
    for x, y in placer.scatter(8, (9.0, 51.0, 9.5, 30.5), 0.7, 0.7):
        mesh.crown((x, y, float(ground(x, y)) + 0.2), rng.uniform(0.4, 0.6), rng)
    # Buildings round the area: the marker is on the west one.
    mesh.box((-14.0, 4.0, -1.0), (0.0, 36.0, rng.uniform(10.0, 16.0)), "wall")
    mesh.box((8.0, 40.0, -1.0), (50.0, 52.0, rng.uniform(8.0, 20.0)), "wall")
    mesh.box((18.0, -12.0, -1.0), (44.0, 0.0, rng.uniform(8.0, 20.0)), "wall")
    mesh.box((60.0, 6.0, 0.0), (72.0, 34.0, rng.uniform(8.0, 20.0)), "wall")
    return _finish("campus", seed, mesh, plan, marker)


def _street(rng, seed) -> Scene:
    """A 160 m x 35 m pedestrian street rising 3 m: shop fronts both sides, lamps, benches, planters."""
    length, depth = 160.0, 35.0
    start = (1.6, depth / 2)
    noise = _ground_noise(rng, 0.04, start)

    def base(x):
        return 3.0 * _smoothstep((np.asarray(x) - 30.0) / 80.0)

    def ground(x, y):
        return base(x) + noise(x, y)

    mesh = _MeshBuilder()
    mesh.grid(_axis(0, length, 0.5), _axis(0, depth, 0.5), ground, "path")
    marker = _marker_panel(mesh, 0.0, start[1], 0.0)
    plan = _RoutePlan((*start, 0.0))
    south, north = 13.0, 22.0
    plan.walk([(6.0, south), (40.0, south), (40.0, 4.0), (44.0, 4.0), (44.0, south), (150.0, south),
               (155.0, depth / 2), (150.0, north), (90.0, north), (90.0, depth - 4.0), (94.0, depth - 4.0),
               (94.0, north), (10.0, north), (6.0, depth / 2), start], ground)
    placer = _Placer(rng, plan)
    for side in (0, 1):
        x = 0.0
        while x < length:
            width = min(rng.uniform(8.0, 16.0), length - x)
            top = float(base(x + width)) + rng.uniform(6.0, 18.0)
            z0 = float(base(x)) - 1.0
            y_front = 0.0 if side == 0 else depth
            out = -1.0 if side == 0 else 1.0
            y_back = y_front + out * 10.0
            mesh.box((x, min(y_front, y_back), z0), (x + width, max(y_front, y_back), top), "wall")
            ground_front = float(base(x + width))
            # Shop window, door frame and awning stand proud of the facade.
            ya, yb = sorted((y_front, y_front - out * 0.08))
            mesh.box((x + 0.5, ya, z0), (x + width - 0.5, yb, ground_front + 0.4), "wall")
            ya, yb = sorted((y_front, y_front - out * 1.3))
            mesh.box((x + 0.3, ya, ground_front + 2.7), (x + width - 0.3, yb, ground_front + 2.85), "furniture",
                     bottom=True)
            x += width
    mesh.box((-10.0, -10.0, -1.0), (0.0, depth + 10.0, rng.uniform(8.0, 14.0)), "wall")
    mesh.box((length, -10.0, 1.5), (length + 10.0, depth + 10.0, rng.uniform(8.0, 14.0)), "wall")
    offset = rng.uniform(0.0, 8.0)
    for x in np.arange(8.0 + offset, length - 4.0, 16.0):
        for y in (9.0, depth - 9.0):
            if placer.take(x, y, 0.3, 0.3):
                _lamp(mesh, x, y, float(ground(x, y)))
    for i, x in enumerate(np.arange(18.0, length - 10.0, 10.0)):
        jitter = rng.uniform(-2.0, 2.0)
        if i % 2 == 0 and placer.take(x + jitter, depth / 2, 0.8, 0.8):
            z = float(ground(x + jitter, depth / 2))
            mesh.box((x + jitter - 0.8, depth / 2 - 0.8, z - 0.1), (x + jitter + 0.8, depth / 2 + 0.8, z + 0.5),
                     "furniture")
            _tree(mesh, rng, x + jitter, depth / 2, z + 0.5)
        elif placer.take(x + jitter, depth / 2, 0.9, 0.22):
            _bench(mesh, x + jitter, depth / 2, float(ground(x + jitter, depth / 2)), 1.8, along_x=True, sink=0.1)
    for x, y in placer.scatter(12, (4.0, length - 4.0, 1.5, 7.0), 0.5, 0.5):
        mesh.box((x - 0.5, y - 0.5, float(ground(x, y)) - 0.1), (x + 0.5, y + 0.5, float(ground(x, y)) + 0.9),
                 "furniture")
    for x, y in placer.scatter(12, (4.0, length - 4.0, depth - 7.0, depth - 1.5), 0.5, 0.5):
        mesh.box((x - 0.5, y - 0.5, float(ground(x, y)) - 0.1), (x + 0.5, y + 0.5, float(ground(x, y)) + 0.9),
                 "furniture")
    return _finish("street", seed, mesh, plan, marker)

"""The map drops what other keyframes saw through: a person who stood still while three keyframes saw them is gone
once later keyframes see the wall behind through that place; a floor and a wall seen at grazing incidence stay.
Then the same on a simulated capture against its true scene (the truth only scores)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hisc4d.cli.main import main
from hisc4d.slam.evaluation import ground_truth_trajectory
from hisc4d.slam.keyframes import KeyframeCloud, voxel_mean
from hisc4d.slam.map_evaluation import map_figures, without_free_space
from hisc4d.slam.mapping import KeyframeBeams, MapParams, build_map
from hisc4d.slam.trajectory import invert, write_tum

ALTITUDES = np.radians(np.linspace(-22.5, 22.5, 128))
COLUMNS = 1024
PERSON = np.array([0.0, 3.0])


def scan(position: np.ndarray, level_T_lidar: np.ndarray, person: bool) -> KeyframeCloud:
    """A 128-beam, 1024-column scan from `position` (its level frame: there, no heading) of a floor (z = 0), a
    back wall (y = 6 m), a side wall (x = 1.5 m, met at grazing incidence along the walk) and, if `person`, a
    0.25 m cylinder 1.8 m high at (0, 3): each beam's nearest hit within 40 m, as a keyframe's 5 cm voxel cloud."""
    az = np.arange(COLUMNS) * 2 * np.pi / COLUMNS
    a, e = np.meshgrid(az, ALTITUDES)
    d = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], -1).reshape(-1, 3) @ level_T_lidar[:3, :3].T
    o = position + level_T_lidar[:3, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        hits = [np.where(d[:, 2] < 0, -o[2] / d[:, 2], np.inf),
                np.where(d[:, 1] > 0, (6.0 - o[1]) / d[:, 1], np.inf),
                np.where(d[:, 0] > 0, (1.5 - o[0]) / d[:, 0], np.inf)]
        if person:  # the ray's entry into the cylinder
            rel, dd = o[:2] - PERSON, d[:, :2]
            qa, qb, qc = (dd ** 2).sum(1), 2 * (rel * dd).sum(1), (rel ** 2).sum() - 0.25 ** 2
            disc = qb ** 2 - 4 * qa * qc
            t = (-qb - np.sqrt(np.where(disc > 0, disc, np.nan))) / (2 * qa)
            z = o[2] + t * d[:, 2]
            hits.append(np.where((disc > 0) & (t > 0) & (z > 0) & (z < 1.8), t, np.inf))
    t = np.min(hits, axis=0)
    ok = (t < 40.0) & (t > 1.0)
    world = o + t[ok, None] * d[ok]
    points, views = voxel_mean(world - position, 0.05, -d[ok])
    views /= np.linalg.norm(views, axis=1, keepdims=True)
    return KeyframeCloud(points.astype(np.float32), views.astype(np.float32))


def tilted(pitch_deg: float, roll_deg: float) -> np.ndarray:
    """The lidar frame in a level frame: tilted, 4 cm above the sensor frame's origin (as an Ouster's)."""
    out = np.eye(4)
    out[:3, :3] = Rotation.from_euler("xy", [pitch_deg, roll_deg], degrees=True).as_matrix()
    out[:3, 3] = [0.0, 0.0, 0.04]
    return out


@pytest.fixture(scope="module")
def walk():
    """Three keyframes while the person stands at (0, 3) (the wearer shifting about, its head tilted), then three
    after it has gone, further back and to the side: their beams through (0, 3) reach the back wall."""
    positions = np.array([[0.0, 0.0, 1.7], [0.3, 0.1, 1.7], [-0.3, 0.2, 1.7],
                          [0.2, -0.5, 1.7], [-0.4, -1.0, 1.7], [0.0, 0.6, 1.7]])
    tilts = [tilted(p, r) for p, r in ((10, 0), (5, -5), (-8, 3), (12, 4), (-5, -6), (0, 8))]
    clouds = [scan(p, t, person=i < 3) for i, (p, t) in enumerate(zip(positions, tilts))]
    poses = np.stack([np.eye(4)] * len(positions))
    poses[:, :3, 3] = positions
    return clouds, poses, KeyframeBeams(np.stack(tilts), ALTITUDES, COLUMNS)


def surfaces(points: np.ndarray) -> dict[str, np.ndarray]:
    on_person = (np.linalg.norm(points[:, :2] - PERSON, axis=1) < 0.35) & (points[:, 2] > 0.1)
    return {"person": on_person, "floor": (np.abs(points[:, 2]) < 0.03) & ~on_person,
            "back wall": np.abs(points[:, 1] - 6.0) < 0.03, "side wall": np.abs(points[:, 0] - 1.5) < 0.03}


def test_a_person_seen_through_later_is_dropped_the_floor_and_a_grazing_wall_stay(walk):
    clouds, poses, beams = walk
    before = build_map(clouds, poses)
    after = build_map(clouds, poses, MapParams(), beams)
    was, now = surfaces(before.points), surfaces(after.points)
    assert was["person"].sum() > 200  # the three standing keyframes put the person in the map
    assert now["person"].sum() < 0.05 * was["person"].sum()
    for name in ("floor", "back wall", "side wall"):
        assert was[name].sum() > 1000, name
        assert now[name].sum() == was[name].sum(), name  # not one voxel of them is taken
    assert after.seen_through == len(before.points) - len(after.points)
    far = np.abs(before.points[:, 0] - 1.5) < 0.03
    assert np.linalg.norm(before.points[far, :2] - poses[0, :2, 3], axis=1).max() > 9.0  # grazing, 8 degrees


def test_without_a_keyframe_behind_nothing_is_taken(walk):
    """Keyframes that only ever saw the person there cannot see through it: a still person who never left stays
    (the map cannot tell it from a pillar)."""
    clouds, poses, beams = walk
    standing = slice(0, 3)
    sub = KeyframeBeams(beams.level_T_lidar[standing], ALTITUDES, COLUMNS)
    m = build_map(clouds[standing], poses[standing], MapParams(), sub)
    assert m.seen_through == 0 and surfaces(m.points)["person"].sum() > 200


def test_one_keyframe_seeing_through_is_not_enough(walk):
    clouds, poses, beams = walk
    keep = [0, 1, 2, 4]
    sub = KeyframeBeams(beams.level_T_lidar[keep], ALTITUDES, COLUMNS)
    m = build_map([clouds[i] for i in keep], poses[keep], MapParams(), sub)
    assert surfaces(m.points)["person"].sum() > 200
    m1 = build_map([clouds[i] for i in keep], poses[keep], MapParams(seen_through_keyframes=1), sub)
    assert surfaces(m1.points)["person"].sum() < 0.05 * surfaces(m.points)["person"].sum()


@pytest.fixture(scope="module")
def building():
    """The 40 s building walk (hisc4d.sim.cache): someone stands still near the start while keyframes see them."""
    from hisc4d.sim.cache import simulated_capture

    return simulated_capture("building", 40.0, 0)


def test_the_map_of_a_simulated_walk_loses_its_ghost_not_its_scene(building, tmp_path):
    """`hisc4d map` with the true trajectory as its front end (so that only the map is judged): the map points off
    the true scene where the people stood mostly go, what is dropped is off the scene, and the scene's scanned
    surface is covered as before."""
    truth = ground_truth_trajectory(building / "gt.npz")
    odom = tmp_path / "odom.txt"
    write_tum(odom, truth.transformed(invert(truth.poses[0])), "test stand-in front end: the true trajectory")
    out = tmp_path / "out"
    assert main(["map", str(building), "-o", str(out), "--odom", str(odom), "--no-mesh", "--no-progress"]) == 0
    new = map_figures(building, out)
    old = map_figures(building, out, *without_free_space(out, mesh=False))
    assert old["map_off_scene_where_people_stood"] > 150
    assert new["map_off_scene_where_people_stood"] < 0.5 * old["map_off_scene_where_people_stood"]
    dropped = old["map_points"] - new["map_points"]
    assert dropped > 100
    assert old["map_off_scene"] - new["map_off_scene"] > 0.95 * dropped  # the new map is the old less those
    assert new["scene_covered_5cm"] > old["scene_covered_5cm"] - 0.001

"""The three-stage window optimizer on a short synthetic capture: what each stage may change, seamless windows,
resume, repeatability, and that it brings both people nearer the truth."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
import torch

from hisc4d.body.layer import BodyModel
from hisc4d.errors import HiscError
from hisc4d.optim.config import load_config
from hisc4d.optim.driver import PersonInput, optimize, windows
from hisc4d.optim.synthetic import make_problem, vertex_error


@pytest.fixture(scope="session")
def body() -> BodyModel:
    return BodyModel.load()


@pytest.fixture(scope="session")
def problem(body):
    torch.set_num_threads(2)
    return make_problem(25.0, seed=3, rate_hz=10.0, body=body)


def cut(person: PersonInput, a: int, b: int) -> PersonInput:
    return replace(person, pose=person.pose[a:b], trans=person.trans[a:b], imu_body_pose=person.imu_body_pose[a:b],
                   lidar_T=None if person.lidar_T is None else person.lidar_T[a:b],
                   points=None if person.points is None else person.points[a:b],
                   viewer_T=None if person.viewer_T is None else person.viewer_T[a:b])


WALK = (130, 160)  # both people walking (10 Hz frames)


def run(problem, body, frames=WALK, tmp=None, **changes):
    cfg = load_config().with_changes(**{"window": 60, "iterations": (4, 4, 4), **changes})
    people = [cut(p, *frames) for p in problem.people]
    return people, optimize(people, problem.scene, cfg, out_dir=tmp, body=body, device="cpu", progress=False)


@pytest.mark.parametrize("stage", [1, 2, 3])
def test_each_stage_moves_only_its_variables(problem, body, stage):
    iterations = tuple(6 if s == stage else 0 for s in (1, 2, 3))
    people, res = run(problem, body, frames=(130, 150), iterations=iterations)
    for p in people:
        r = res[p.name]
        moved_trans = np.abs(r.trans - p.trans).max()
        moved_root = np.abs(r.pose[:, :3] - p.pose[:, :3]).max()
        moved_body = np.abs(r.pose[:, 3:] - p.pose[:, 3:]).max()
        assert moved_trans > 1e-4
        assert (moved_root > 1e-4) == (stage >= 2), moved_root
        assert (moved_body > 1e-5) == (stage == 3), moved_body
        assert moved_root < 1e-5 or stage >= 2


def test_window_spans_overlap_by_the_fixed_frames():
    assert windows(1200, 500, 10) == [(0, 500), (490, 990), (980, 1200)]
    assert windows(300, 500, 10) == [(0, 300)]


def test_windows_join_without_a_jump(problem, body):
    people, res = run(problem, body, frames=(100, 165), window=25, fixed_boundary_frames=5, iterations=(6, 6, 6))
    spans = windows(65, 25, 5)
    seams = [start + 5 for start, _ in spans[1:]]
    for p in people:
        t = res[p.name].trans
        acc = np.linalg.norm(t[2:] - 2 * t[1:-1] + t[:-2], axis=1)  # acc[i] is centred on frame i + 1
        at_seam = np.array([acc[s - 3 : s + 2].max() for s in seams])
        interior = np.delete(acc, np.concatenate([np.arange(s - 3, s + 2) for s in seams]))
        # the input's 1 cm jitter sets the per-frame acceleration after these few iterations: a seam may reach the
        # interior's worst, a jump (an uncarried correction of centimetres) goes well past it
        assert at_seam.max() <= 1.5 * interior.max(), (p.name, at_seam, interior.max())
        initial = np.linalg.norm(p.trans[2:] - 2 * p.trans[1:-1] + p.trans[:-2], axis=1)
        assert acc.mean() < initial.mean()  # smoother than the input, seams included


def test_resume_gives_the_uninterrupted_result(problem, body, tmp_path):
    kw = dict(frames=(100, 165), window=25, fixed_boundary_frames=5)
    _, whole = run(problem, body, tmp=tmp_path / "a", **kw)
    first = tmp_path / "a" / "wearer_window0000.npz"
    stamp = first.stat().st_mtime_ns
    for name in ("wearer_window0001.npz", "wearer_window0002.npz", "second_window0002.npz"):
        (tmp_path / "a" / name).unlink()  # stopped after the first window of the wearer
    _, resumed = run(problem, body, tmp=tmp_path / "a", **kw)
    assert first.stat().st_mtime_ns == stamp  # taken from the checkpoint, not recomputed
    for name in whole:
        assert np.array_equal(whole[name].pose, resumed[name].pose)
        assert np.array_equal(whole[name].trans, resumed[name].trans)


def test_checkpoints_of_other_settings_are_not_reused(problem, body, tmp_path):
    _, a = run(problem, body, frames=(130, 150), tmp=tmp_path)
    _, b = run(problem, body, frames=(130, 150), tmp=tmp_path, learning_rate=0.003)
    assert not np.array_equal(a["wearer"].trans, b["wearer"].trans)


def test_repeatable_for_a_seed(problem, body):
    _, a = run(problem, body, frames=(130, 155))
    _, b = run(problem, body, frames=(130, 155))
    for name in a:
        assert np.array_equal(a[name].pose, b[name].pose) and np.array_equal(a[name].trans, b[name].trans)


def test_brings_both_people_nearer_the_truth(problem, body):
    frames = (100, 160)
    people, res = run(problem, body, frames=frames, window=60, iterations=(20, 20, 30), learning_rate=0.002)
    for p in people:
        truth = replace(problem.truth[p.name], pose=problem.truth[p.name].pose[frames[0]:frames[1]],
                        trans=problem.truth[p.name].trans[frames[0]:frames[1]])
        before = vertex_error(body, p.betas, p.pose, p.trans, truth, every=4)
        after = vertex_error(body, p.betas, res[p.name].pose, res[p.name].trans, truth, every=4)
        assert after < 0.8 * before, (p.name, before, after)


def test_bad_config_file_names_itself(tmp_path):
    bad = tmp_path / "w.json"
    bad.write_text(json.dumps({"weights": {"trans": 1.0}}))
    with pytest.raises(HiscError, match="w.json: weights missing"):
        load_config(bad)
    bad.write_text('{"lerning_rate": 1}')
    with pytest.raises(HiscError, match="unknown settings lerning_rate"):
        load_config(bad)
    bad.write_text("{")
    with pytest.raises(HiscError, match="not JSON"):
        load_config(bad)


def standing(problem, name: str, frames: int, noise_m: float = 0.0) -> PersonInput:
    """The person of the synthetic problem standing still in its first pose, with no LiDAR points; `noise_m`: the
    translation's frame-to-frame noise (a tracked estimate is never exactly still)."""
    p = next(q for q in problem.people if q.name == name)
    hold = lambda a: np.repeat(a[:1], frames, 0)
    trans = hold(p.trans) + np.random.default_rng(0).normal(0.0, noise_m, (frames, 3))
    return PersonInput(name, hold(p.pose), trans, p.betas, imu_body_pose=hold(p.imu_body_pose))


def box_mesh(centre: np.ndarray, size: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    import open3d as o3d
    box = o3d.geometry.TriangleMesh.create_box(*size).translate(centre - size / 2).subdivide_midpoint(2)
    return np.asarray(box.vertices), np.asarray(box.triangles)


def test_a_standing_person_stays_still(problem, body):
    """A body standing still (0.1 mm of noise), seen by no point: nothing in the data moves it, so it must not
    start to jitter. Adam's steps are about the learning rate (1 mm) whatever the gradient's size; before (L_trans
    weight 100, a fresh Adam per stage) the terms of the feet and round-off moved each frame that way, the
    pelvis's second differences 3.9 mm on average here (the demo's 6 s standing: ACC 0.0 -> 2.5 m/s^2); now 1.3."""
    person = standing(problem, "second", 40, noise_m=1e-4)
    cfg = load_config().with_changes(window=60, iterations=(20, 10, 10))
    r = optimize([person], problem.scene, cfg, body=body, device="cpu", progress=False)["second"]
    second_difference = lambda t: np.linalg.norm(t[2:] - 2 * t[1:-1] + t[:-2], axis=1)
    assert second_difference(r.trans).mean() < 2e-3, second_difference(r.trans).mean()


def test_a_body_inside_the_scene_is_not_pushed_out(problem, body):
    """A person mapped where it stood leaves a closed blob in the scene mesh around its body (the demo's second
    person: 20-85 % of its L_coll vertices behind the surface in 327 of 594 frames). Before, L_coll pushed the body
    out of its own ghost (the demo: 0.25 m off, global MPJPE 53 -> 259 mm in its first 150 frames); a frame whose
    initial body is that far inside takes no scene terms."""
    from hisc4d.optim.driver import SceneInput
    person = standing(problem, "second", 20)
    pelvis = person.trans[0]
    floor = problem.scene
    ghost_v, ghost_f = box_mesh(pelvis + np.array([0.0, 0.0, 0.1]), np.array([0.45, 0.35, 1.0]))
    scene = SceneInput(np.concatenate([floor.vertices, ghost_v]),
                       np.concatenate([floor.faces, ghost_f + len(floor.vertices)]))
    cfg = load_config().with_changes(window=60, iterations=(20, 10, 0))
    r = optimize([person], scene, cfg, body=body, device="cpu", progress=False)["second"]
    assert np.abs(r.trans - person.trans).max() < 0.01


def test_l_v2p_leaves_out_the_vertices_the_crop_could_not_keep(problem, body):
    """The tracker drops returns within the static map's tolerance of the scene (the feet on the floor). L_v2p's
    visible vertices there have no point of their own; paired with the lowest kept points they lifted the body (the
    demo's second person 5-16 cm up in its seen frames). Left out (points_scene_margin_m), they do not: a body
    that starts at the truth stays there."""
    from scipy.spatial.transform import Rotation

    from hisc4d.metrics.scene import visible_vertices
    from hisc4d.track.frames import to_sensor
    from hisc4d.track.second_person import posed

    person = standing(problem, "second", 10)
    on_floor, _ = posed(body, person.pose[:1], person.trans[:1], person.betas)
    person = replace(person, trans=person.trans - [0.0, 0.0, on_floor[0][:, 2].min()])  # the floor is z = 0
    true_trans = person.trans.copy()  # the body starts at the truth: any move is the term's bias
    verts, joints = posed(body, person.pose[:1], true_trans[:1], person.betas)
    floor_z = 0.0
    viewer = np.eye(4)  # a helmet LiDAR 2 m away, tilted 45 degrees down at the person
    viewer[:3, :3] = Rotation.from_euler("y", 45, degrees=True).as_matrix()
    viewer[:3, 3] = joints[0, 0] + [-2.0, 0.0, 0.0]
    viewer[2, 3] = floor_z + 1.7
    beams = np.linspace(-22.5, 22.5, 128)
    seen = verts[0][visible_vertices(to_sensor(viewer, verts[0]), beams, 1024)]
    kept = seen[seen[:, 2] >= floor_z + 0.1]
    assert len(seen) - len(kept) > 20  # the feet were in view
    person = replace(person, points=[kept] * 10, viewer_T=np.repeat(viewer[None], 10, 0), viewer_beams_deg=beams)
    cfg = load_config()
    # L_v2p alone with L_trans: the feet's own terms would set the height too
    cfg = cfg.with_changes(window=60, iterations=(40, 0, 0), weights={**cfg.weights, "cont": 0.0, "coll": 0.0})
    lift = {}
    for margin in (None, 0.1):
        r = optimize([replace(person, points_scene_margin_m=margin)], problem.scene, cfg, body=body, device="cpu",
                     progress=False)["second"]
        lift[margin] = float(np.mean(r.trans[:, 2] - true_trans[:, 2]))
    assert abs(lift[0.1]) < 5e-4 and lift[None] > 2e-3, lift  # 0.07 mm and 3.9 mm

"""First-person localisation (paper eqs. 3-7): the pelvis from the LiDAR and the head's rotation, t_hl from the
start frames, the Procrustes yaw, the shape from the suit's skeleton, and `hisc4d localize` on a simulated capture
with Baselines 1 and 2 evaluated by `hisc4d eval` against the simulator's truth."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from hisc4d.body.layer import BodyModel
from hisc4d.capture import write_tum
from hisc4d.cli.main import main
from hisc4d.localize.evaluation import wearer_errors
from hisc4d.localize.first_person import head_to_lidar_at_start, pelvis_from_lidar, procrustes_yaw
from hisc4d.localize.imu_pose import fit_betas_to_skeleton, rest_joints
from hisc4d.sim.motion import pn_studio_template
from sim_truth import gt_trajectory



@pytest.fixture(scope="module")
def sim_capture(sim_gym20) -> Path:
    return sim_gym20


def test_pelvis_from_lidar_inverts_the_mount_on_a_turned_head():
    rng = np.random.default_rng(0)
    rots = Rotation.random(50, random_state=1).as_matrix()
    head = rng.normal(0, 1, (50, 3))
    pelvis = head + rng.normal(0, 0.3, (50, 3))
    mount = np.array([0.0, 0.22, 0.03])
    lidar = head + np.einsum("fab,b->fa", rots, mount)
    assert np.allclose(head_to_lidar_at_start(lidar, head, rots), mount)
    assert np.allclose(pelvis_from_lidar(lidar, rots, mount, pelvis - head), pelvis)


def test_procrustes_yaw_finds_the_turn_of_a_noisy_trajectory():
    rng = np.random.default_rng(2)
    walk = np.cumsum(rng.normal(0, 0.3, (400, 3)), axis=0) + [0.0, 0.0, 0.9]
    turned = walk @ Rotation.from_euler("z", 7.5, degrees=True).as_matrix().T + rng.normal(0, 0.02, walk.shape)
    turned[:, 2] += 0.3  # a height offset must not enter a turn about gravity
    assert np.degrees(procrustes_yaw(walk, turned)) == pytest.approx(7.5, abs=0.1)
    assert procrustes_yaw(walk, walk) == pytest.approx(0.0, abs=1e-12)


def test_the_shape_is_recovered_from_the_suit_skeleton():
    body = BodyModel.load(dtype=torch.float64)
    betas = np.array([0.5, -1.5, 0.3, 0.0, 0.2, -0.4, 0.1, 0.0, 0.3, -0.2])
    template = pn_studio_template(rest_joints(body, betas))
    fitted, rms = fit_betas_to_skeleton(template, body)
    assert rms < 0.002
    bone = rest_joints(body, fitted) - rest_joints(body, betas)
    assert np.abs(bone).max() < 0.01  # joints within 1 cm (betas that barely move joints are not identifiable)


def test_hisc4d_localize_baselines_on_a_simulated_capture(sim_capture, tmp_path, capsys):
    traj = tmp_path / "gt.tum"
    write_tum(gt_trajectory(sim_capture), traj)
    out = tmp_path / "out"
    assert main(["sync", str(sim_capture), "-o", str(out), "--trajectory", str(traj), "--no-progress",
                 "--no-plot"]) == 0
    assert main(["localize", str(sim_capture), "-o", str(out)]) == 0
    for name in ("persons/wearer/baseline1.npz", "persons/wearer/baseline2.npz", "localize.json",
                 "localize_top.png"):
        assert (out / name).is_file(), name
    doc = json.loads((out / "localize.json").read_text())
    assert doc["head_to_lidar_source"] == "start frames"
    assert np.linalg.norm(np.array(doc["head_to_lidar_m"]) - [0.0, 0.22, 0.03]) < 0.03  # the simulated mount
    capsys.readouterr()
    assert main(["eval", str(out), "--gt", str(sim_capture), "--json", "--no-progress"]) == 0
    m = json.loads(capsys.readouterr().out)["persons"]["wearer"]
    b1, b2 = m["baseline1"], m["baseline2"]
    assert {"gle_m", "mpjpe_m", "fse_m", "acc_mps2"} <= set(b2)
    assert b2["mpjpe_m"] < 0.06 and b2["mpjpe_m"] < b1["mpjpe_m"]  # a 20 s walk: the suit has drifted little
    errors = wearer_errors(out, sim_capture)  # GLE for a walk that need not end where it starts
    e1, e2 = errors["baseline1"]["end_to_start_error_m"], errors["baseline2"]["end_to_start_error_m"]
    assert e2 < 0.1 and e2 < e1
    assert errors["baseline2"]["gle_m"] == pytest.approx(b2["gle_m"], rel=1e-6)


def test_hisc4d_localize_without_sync_says_what_to_run(tmp_path, capsys):
    assert main(["localize", str(tmp_path), "-o", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "hisc4d sync" in err and err.count("\n") == 1

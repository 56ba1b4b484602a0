"""`hisc4d refine` end to end on the shared 20 s simulated capture (with the simulator's LiDAR poses as the
trajectory, tests only): every stage's files, the second person's tracked points against the simulator's visible
pixels, "ours" against Baseline 2 on the metrics where the paper's beats it (Table 3), a rerun resumed from the
checkpoints, the export, and `hisc4d eval`'s table."""

from __future__ import annotations

import contextlib
import io
import pickle
from pathlib import Path

import numpy as np
import pytest

from hisc4d.capture.trajectory import write_tum
from hisc4d.cli.main import main
from sim_truth import gt_trajectory


@pytest.fixture(scope="module")
def refined(sim_gym20, tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("refine")
    traj = root / "gt.tum"
    write_tum(gt_trajectory(sim_gym20), traj)
    out = root / "out"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert main(["refine", str(sim_gym20), "-o", str(out), "--trajectory", str(traj), "--no-progress",
                     "--threads", "1", "--device", "cpu"]) == 0
    (root / "refine_stdout.txt").write_text(printed.getvalue())
    return out


@pytest.fixture(scope="module")
def report(refined, sim_gym20) -> dict:
    from hisc4d.metrics.evaluate import evaluate

    return evaluate(refined, sim_gym20)


def test_every_stage_leaves_its_files(refined):
    for name in ("map/traj_slam.txt", "scene_mesh.ply", "map.ply", "lidar_trajectory.tum", "sync.json",
                 "calib.json", "localize.json", "track.json", "refine.json", "persons/second/points.npz"):
        assert (refined / name).is_file(), name
    for role in ("wearer", "second"):
        for method in ("baseline1", "baseline2", "ours"):
            assert (refined / "persons" / role / f"{method}.npz").is_file(), (role, method)
        assert sorted((refined / "optim").glob(f"{role}_window*.npz"))


def test_tracked_points_are_the_second_persons(refined, sim_gym20):
    gt = np.load(sim_gym20 / "gt.npz")
    frame_times = gt["frame_column_times_s"][:, -1] + float(gt["sensor_clock_start_ns"]) * 1e-9
    starts = np.concatenate([[0], np.cumsum(gt["second_visible_counts"])])
    z = np.load(refined / "persons/second/points.npz")
    mine_starts = np.concatenate([[0], np.cumsum(z["counts"])])
    tp = fp = fn = 0
    for i, t in enumerate(z["lidar_time_s"]):
        g = int(np.argmin(np.abs(frame_times - t)))
        assert abs(frame_times[g] - t) < 1e-3
        truth = set(gt["second_visible_pixels"][starts[g]:starts[g + 1]].tolist())
        mine = set(z["pixels"][mine_starts[i]:mine_starts[i + 1]].tolist())
        tp, fp, fn = tp + len(truth & mine), fp + len(mine - truth), fn + len(truth - mine)
    assert tp / (tp + fp) > 0.9 and tp / (tp + fn) > 0.9, (tp, fp, fn)


def test_ours_beats_baseline2_where_the_paper_does(report):
    """Table 3: the paper's "ours" is better than Baseline 2 on CD_foot, FSE, ACC and GLE of the first person and
    CD_foot, FSE, ACC and CD_v2p of the second (averages over its sequences)."""
    persons = report["persons"]
    wins = {"wearer": ("cd_foot_m", "fse_m", "acc_mps2", "gle_m"), "second": ("cd_foot_m", "fse_m", "acc_mps2",
                                                                            "cd_v2p_m")}
    worse = [(role, key, persons[role]["baseline2"][key], persons[role]["ours"][key])
             for role, keys in wins.items() for key in keys
             if not persons[role]["ours"][key] < persons[role]["baseline2"][key]]
    assert not worse, worse
    for role in wins:
        assert persons[role]["ours"]["l_coll_m"] <= persons[role]["baseline2"]["l_coll_m"] + 1e-4
        assert persons[role]["baseline2"]["mpjpe_m"] < persons[role]["baseline1"]["mpjpe_m"]


def test_a_rerun_takes_every_finished_window(refined, sim_gym20, capsys):
    """The driver's own test stops a run between windows; here the CLI's rerun must reuse every stage."""
    stamps = {p.name: p.stat().st_mtime_ns for p in (refined / "optim").glob("*.npz")}
    ours = np.load(refined / "persons/wearer/ours.npz")["poses"]
    assert main(["refine", str(sim_gym20), "-o", str(refined), "--no-progress", "--no-export", "--no-eval"]) == 0
    assert {p.name: p.stat().st_mtime_ns for p in (refined / "optim").glob("*.npz")} == stamps
    assert np.array_equal(np.load(refined / "persons/wearer/ours.npz")["poses"], ours)
    assert main(["refine", str(refined / "nowhere"), "-o", str(refined), "--no-progress"]) == 2
    assert "no such capture folder" in capsys.readouterr().err


def test_export_holds_every_format(refined):
    ex = refined / "export"
    with open(ex / "sloper4d.pkl", "rb") as f:
        doc = pickle.load(f)
    n = doc["frame_num"]
    assert doc["first_person"]["lidar_traj"].shape[1] == 9 and doc["first_person"]["opt_pose"].shape == (n, 72)
    second = doc["second_person"]
    for key in ("pose", "mocap_trans", "trans", "beta", "gender", "point_clouds", "point_frame", "opt_pose",
                "opt_trans"):
        assert key in second, key
    assert len(second["point_clouds"]) == len(second["point_frame"])
    for role in ("wearer", "second"):
        z = np.load(ex / f"{role}_ours_amass.npz")
        assert z["joints"].shape == (n, 24, 3) and z["lidar_time_s"].shape == (n,) and z["poses"].shape == (n, 72)
        assert (ex / f"{role}_ours_pelvis.tum").is_file()
    assert (ex / "scene_mesh.ply").is_file() and (ex / "second_points.npz").is_file()


def test_the_summary_and_eval_print_the_comparison_table(refined, report, capsys):
    summary = (refined.parent / "refine_stdout.txt").read_text()
    for word in ("map", "track", "optimize", "wearer B1", "wearer B2", "wearer ours", "second B1", "second B2",
                 "second ours", "CD_foot", "CD_v2p", "GLE", "ACC", "FSE", "L_coll"):
        assert word in summary, word
    from hisc4d.cli.eval import print_table

    print_table(report)  # what `hisc4d eval OUT --gt CAPTURE` prints below its header lines
    text = capsys.readouterr().out
    assert "mpjpe" in text and "per-vertex" in text
    assert "ate_m" in report and report["ate_m"] < 0.01  # the simulator's own poses


def test_the_ablation_runs_each_set_of_loss_groups_and_eval_prints_its_table(refined, sim_gym20, tmp_path, capsys):
    """`hisc4d refine --ablation` (paper Table 5) on a copy of the output, with 2 iterations a stage: four more
    runs, each with only its groups' weights, and `hisc4d eval --ablation` prints one row per run and ours."""
    import json
    import shutil

    from hisc4d.optim.ablation import ABLATIONS, LOSS_GROUPS, ablated_config, ablation_name
    from hisc4d.optim.config import DEFAULT_FILE, load_config

    smt = ablated_config(load_config(), ("smt",))
    assert {n for n, w in smt.weights.items() if w > 0} == set(LOSS_GROUPS["smt"])
    from hisc4d.cli.eval import print_ablation

    out = tmp_path / "out"
    # Baseline 1 is no row of the table: left out, its evaluation would only cost time.
    shutil.copytree(refined, out, ignore=shutil.ignore_patterns("export", "optim", "baseline1.npz"))
    print_ablation({"output": str(out)})
    assert "no ablation results" in capsys.readouterr().out
    settings = json.loads(DEFAULT_FILE.read_text())
    settings["iterations"] = [2, 2, 2]
    config = tmp_path / "quick.json"
    config.write_text(json.dumps(settings))
    assert main(["refine", str(sim_gym20), "-o", str(out), "--config", str(config), "--ablation", "--no-export",
                 "--no-eval", "--no-progress", "--threads", "1", "--device", "cpu"]) == 0
    poses = {}
    for groups in ABLATIONS:
        for role in ("wearer", "second"):
            poses[role, groups] = np.load(out / "ablation/persons" / role / f"{ablation_name(groups)}.npz")["poses"]
    for role in ("wearer", "second"):
        ours = np.load(out / "persons" / role / "ours.npz")["poses"]
        assert not np.array_equal(poses[role, ("smt",)], ours)
        assert not np.array_equal(poses[role, ("smt", "self", "phy")], poses[role, ("smt", "self", "scene")])
    capsys.readouterr()
    assert main(["eval", str(out), "--ablation", "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "ablation, wearer:" in text and "ablation, second:" in text and "not run" not in text
    table = text[text.index("ablation, wearer:"):]
    assert table.count("\n") >= 2 * (len(ABLATIONS) + 2) and "GLE" in table and "CD_v2p" in table

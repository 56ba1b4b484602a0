"""Jump sync: the gravity-fixed apex fit, jump detection against walking and stairs, jump matching, the clock from
jumps and through the host receive times, SLERP resampling, and the whole stage on a simulated capture (sync
error against the simulator's clocks at most 2 ms)."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hisc4d.capture import open_capture, write_tum
from hisc4d.capture.performer import PN_CHANNELS, PerformerMotion
from hisc4d.cli.main import main
from hisc4d.errors import HiscError
from hisc4d.mocap.bvh import Bvh, Joint
from hisc4d.sync.align import align_jump
from hisc4d.sync.clock import ClockModel, clock_via_receive_times, fit_clock, match_apexes, sync_error_s
from hisc4d.capture.trajectory import Trajectory, read_tum
from hisc4d.slam.odometry import run_odometry
from hisc4d.slam.scans import find_capture
from hisc4d.sync.jump_scans import refine_jump_poses
from hisc4d.sync.jumps import GRAVITY, Apex, JumpParams, find_apexes, fit_apex
from hisc4d.sync.pipeline import SyncConfig, sync_capture
from hisc4d.sync.resample import resample, slerp
from sim_truth import gt_trajectory


@pytest.fixture(scope="module")
def sim_capture(sim_gym20) -> Path:
    return sim_gym20


def true_clock(capture: Path, role: str, bvh_rows: bool = False) -> ClockModel:
    gt = np.load(capture / "gt.npz")
    t0 = float(gt["sensor_clock_start_ns"]) * 1e-9
    off, rate = gt[f"{role}_mocap_clock"]
    if bvh_rows:  # a BVH file counts its rows from the suit's first frame
        off = off + rate * np.ceil(-off / rate * 100.0) / 100.0
    return ClockModel(t0 + off, rate)


def ballistic(t: np.ndarray, apex_s: float, height_m: float = 0.3) -> np.ndarray:
    """A jump's flight part: h0 - g/2 (t - tp)^2, clipped at the standing height 0."""
    return np.maximum(0.0, height_m - 0.5 * GRAVITY * (t - apex_s) ** 2)


def test_fit_apex_is_exact_on_a_parabola_far_from_time_zero():
    t = 1234.0 + np.arange(7) * 0.05
    tp, h0 = 1234.1637, 1.91
    tf, hf, se = fit_apex(t, h0 - 0.5 * GRAVITY * (t - tp) ** 2)
    assert tf == pytest.approx(tp, abs=1e-9) and hf == pytest.approx(h0, abs=1e-9) and se < 1e-9


def test_fit_apex_with_noise_is_within_its_standard_error():
    rng = np.random.default_rng(1)
    errs, ses = [], []
    for _ in range(200):
        tp = rng.uniform(0.1, 0.2)
        t = np.arange(7) * 0.05
        h = 0.3 - 0.5 * GRAVITY * (t - tp) ** 2 + rng.normal(0, 0.005, t.size)
        tf, _, se = fit_apex(t, h)
        errs.append(tf - tp)
        ses.append(se)
    assert np.std(errs) == pytest.approx(np.mean(ses), rel=0.35)
    assert np.max(np.abs(errs)) < 0.006


def walk_with_jumps(hz: float, apexes, duration_s: float = 40.0, stairs_at_s: float = 20.0):
    """Standing, two-footed jumps, a 5 cm walking bob at 2 Hz and a 3 m flight of stairs taking 6 s."""
    t = np.arange(0.0, duration_s, 1.0 / hz)
    h = 1.7 + sum(ballistic(t, a) for a in apexes)
    walking = (t > 8) & (t < duration_s - 8)
    h += np.where(walking, 0.025 * np.sin(2 * np.pi * 2.0 * t), 0.0)
    h += 3.0 * np.clip((t - stairs_at_s) / 6.0, 0, 1)
    return t, h


def test_jumps_are_found_but_not_walking_or_stairs_and_the_apex_is_sub_frame():
    apexes = [3.0137, 3.7211, 36.4432]
    t, h = walk_with_jumps(20.0, apexes)
    found = find_apexes(t, h)
    assert [round(a.time_s, 1) for a in found] == [round(a, 1) for a in apexes]
    assert max(abs(a.time_s - b) for a, b in zip(found, apexes)) < 1e-3  # 20 Hz frames are 50 ms apart
    assert all(a.fitted for a in found)


def test_dropped_frames_leave_the_apex_where_it_is():
    apexes = [3.0137, 36.4432]
    t, h = walk_with_jumps(100.0, apexes)
    rng = np.random.default_rng(4)
    keep = rng.random(t.size) > 0.05
    keep[np.searchsorted(t, 3.0):np.searchsorted(t, 3.0) + 9] = False  # a burst at the apex
    found = find_apexes(t[keep], h[keep])
    assert len(found) == 2
    assert max(abs(a.time_s - b) for a, b in zip(found, apexes)) < 5e-4


def flexing_head(t: np.ndarray, apex_s: float) -> np.ndarray:
    """A head in a jump: the ballistic flight with the neck dipping 4 cm just after the apex (no parabola)."""
    flight = ballistic(t, apex_s)
    return 1.9 + flight - 0.04 * np.exp(-((t - apex_s - 0.06) / 0.08) ** 2) * (flight > 0)


def test_aligning_the_jump_shapes_removes_the_parabolas_bias_on_a_flexing_head():
    shift, apex_s = 1234.56789, 3.0137  # LiDAR clock - suit clock; the true apex on the suit's clock
    mt = np.arange(0.0, 8.0, 0.01)
    worst_parabola, worst_aligned = 0.0, 0.0
    for phase in (0.0, 0.011, 0.023, 0.037):  # where the 20 Hz LiDAR frames fall against the jump
        lt = np.arange(0.0, 8.0, 0.05) + phase
        la = find_apexes(lt + shift, flexing_head(lt, apex_s))[0]
        ma = find_apexes(mt, flexing_head(mt, apex_s))[0]
        al = align_jump(lt + shift, flexing_head(lt, apex_s) + 0.2, mt, flexing_head(mt, apex_s), la.time_s,
                        ma.time_s)
        assert al.aligned and al.samples >= 10
        worst_parabola = max(worst_parabola, abs(la.time_s - shift - ma.time_s))
        worst_aligned = max(worst_aligned, abs(al.lidar_time_s - shift - ma.time_s))
    assert worst_parabola > 0.003  # the two parabolas pair the suit's apex with the wrong LiDAR time
    assert worst_aligned < 1e-4


def test_aligning_skips_a_burst_of_dropped_suit_frames():
    shift, apex_s = 50.0, 3.0137
    lt = np.arange(0.0, 8.0, 0.05) + 0.013
    mt = np.arange(0.0, 8.0, 0.01)
    keep = (mt < 2.95) | (mt > 3.08)  # the suit lost the frames around the apex
    mh = flexing_head(mt, apex_s) + np.where(keep, 0.0, 0.5)  # what a straight line across the gap would not see
    ma = find_apexes(mt[keep], mh[keep])[0]
    al = align_jump(lt + shift, flexing_head(lt, apex_s), mt[keep], mh[keep], apex_s + shift, ma.time_s)
    assert al.aligned and abs(al.lidar_time_s - shift - ma.time_s) < 5e-4
    assert al.samples < np.sum(np.abs(lt - apex_s) <= 0.3)
    few = align_jump(lt + shift, flexing_head(lt, apex_s), mt[keep], mh[keep], apex_s + shift, ma.time_s,
                     half_window_s=0.06)
    assert not few.aligned and few.lidar_time_s == apex_s + shift


def apex(t: float) -> Apex:
    return Apex(t, 0.3, 0.3, 0.001, t, np.array([t]), np.array([0.3]))


def test_matching_survives_a_jump_that_one_stream_missed():
    truth = ClockModel(1234.5, 1.0001)
    mocap_jumps = [3.0, 3.7, 4.4, 60.0, 60.7]
    lidar = [apex(truth.to_lidar(m)) for m in mocap_jumps[1:]]  # the LiDAR missed the first hop
    pairs = match_apexes(lidar, [apex(m) for m in mocap_jumps])
    assert [round(b.time_s, 1) for _, b in pairs] == [3.7, 4.4, 60.0, 60.7]
    est = fit_clock(pairs)
    assert est.offset_s == pytest.approx(truth.offset_s, abs=1e-9) and est.rate == pytest.approx(truth.rate)


def test_clock_from_the_start_and_end_jumps():
    truth = ClockModel(-2.75, 1 - 150e-6)
    pairs = [(apex(truth.to_lidar(m)), apex(m)) for m in (5.0, 600.0)]
    est = fit_clock(pairs)
    assert sync_error_s(est, truth, np.array([0.0, 620.0])) < 1e-9
    assert est.ppm == pytest.approx(truth.ppm, rel=1e-6)
    one = fit_clock(pairs[:1])
    assert one.rate == 1.0 and one.to_lidar(5.0) == pytest.approx(truth.to_lidar(5.0))


def test_the_second_clock_through_the_host_receive_times():
    rng = np.random.default_rng(2)
    wearer, second = ClockModel(3.0, 1 + 120e-6), ClockModel(1.6, 1 - 60e-6)
    host = ClockModel(5000.0, 1 + 30e-6)  # the host clock against the LiDAR's

    def received(clock, m):
        delay = 0.004 + rng.gamma(2.0, 0.00075, m.size)
        late = rng.random(m.size) < 0.01
        return host.to_lidar(clock.to_lidar(m) + delay + late * rng.uniform(0.01, 0.05, m.size))

    mw = np.arange(-300, 6000) / 100.0
    ms = np.arange(-160, 6000) / 100.0
    est = clock_via_receive_times(wearer, mw, received(wearer, mw), ms, received(second, ms))
    assert sync_error_s(est, second, ms) < 1e-4


def test_slerp_halfway_and_the_short_way_round():
    q0 = Rotation.from_euler("z", 10, degrees=True).as_quat()
    q1 = -Rotation.from_euler("z", 50, degrees=True).as_quat()  # the same rotation, the other sign
    mid = Rotation.from_quat(slerp(q0[None], q1[None], np.array([0.5])))
    assert mid.as_euler("zyx", degrees=True)[0, 0] == pytest.approx(30.0)


def spinning_motion(times_s: np.ndarray) -> PerformerMotion:
    """A root that turns about Y at 90 deg/s and moves 1 m/s along X."""
    joints = [Joint("Hips", -1, np.zeros(3), PN_CHANNELS)]
    motion = np.zeros((len(times_s), 6))
    motion[:, 0] = times_s * 100.0
    motion[:, 3] = ((times_s * 90.0 + 180.0) % 360.0) - 180.0
    return PerformerMotion("wearer", Bvh(joints, 0.01, motion), times_s, np.round(times_s * 100).astype(np.int64))


def test_resampling_is_slerp_and_linear_and_marks_gaps():
    frames = np.arange(0, 500)
    frames = frames[(frames < 200) | (frames >= 230)]  # 30 dropped frames
    m = spinning_motion(frames / 100.0)
    clock = ClockModel(1234.0, 1.0)
    lidar_t = 1234.0 + np.array([0.5, 1.234, 2.15, 4.3333, 6.0])
    r = resample(m, clock, lidar_t)
    assert r.valid.tolist() == [True, True, False, True, False]  # in the gap; past the last frame
    ok = r.valid
    assert np.allclose(r.bvh.motion[ok, 0], (lidar_t[ok] - 1234.0) * 100.0)
    yaw = r.bvh.motion[ok, 3]
    want = ((lidar_t[ok] - 1234.0) * 90.0 + 180.0) % 360.0 - 180.0
    assert np.allclose(yaw, want, atol=1e-6)


def test_sync_config_rejects_unknown_settings():
    with pytest.raises(HiscError, match="unknown sync setting"):
        SyncConfig.from_dict({"min_prominence_m": 0.1, "wobble": 3}, "cfg.json")
    assert SyncConfig.from_dict({"min_prominence_m": 0.1}).jumps.min_prominence_m == 0.1
    with pytest.raises(HiscError, match="wearer_point"):
        SyncConfig.from_dict({"wearer_point": "knees"}, "cfg.json")


def test_sync_error_on_the_simulated_device_log_is_at_most_2_ms(sim_capture):
    cap = open_capture(sim_capture)
    result = sync_capture(cap, gt_trajectory(sim_capture))
    assert len(result.performers["wearer"].pairs) >= 2
    for role in ("wearer", "second"):
        err = sync_error_s(result.performers[role].clock, true_clock(sim_capture, role),
                           cap.performers[role].mocap_time_s)
        assert err <= 0.002, f"{role}: {err * 1e3:.2f} ms"
    assert "receive" in result.performers["second"].clock.method


def test_sync_of_a_folder_without_the_device(sim_capture, tmp_path):
    for name in ("ouster.pcap", "ouster.json"):
        os.symlink(sim_capture / name, tmp_path / name)
    shutil.copy(sim_capture / "wearer.bvh", tmp_path / "helmet_guy.bvh")
    shutil.copy(sim_capture / "second.bvh", tmp_path / "other.bvh")
    (tmp_path / "capture.json").write_text(json.dumps({"wearer": "helmet_guy.bvh", "second": "other.bvh"}))
    cap = open_capture(tmp_path)
    result = sync_capture(cap, gt_trajectory(sim_capture))
    err = sync_error_s(result.performers["wearer"].clock, true_clock(sim_capture, "wearer", bvh_rows=True),
                       cap.performers["wearer"].mocap_time_s)
    assert err <= 0.002
    assert any("assumed to share the wearer's clock" in w for w in result.warnings)


def test_hisc4d_sync_and_eval(sim_capture, tmp_path, capsys):
    traj = tmp_path / "odom.tum"
    write_tum(gt_trajectory(sim_capture), traj)
    out = tmp_path / "out"
    assert main(["sync", str(sim_capture), "-o", str(out), "--trajectory", str(traj), "--no-progress"]) == 0
    for name in ("sync.json", "calib.json", "sync.png", "wearer_at_lidar.npz", "second_at_lidar.npz"):
        assert (out / name).is_file(), name
    doc = json.loads((out / "sync.json").read_text())
    assert doc["capture_kind"] == "device" and set(doc["performers"]) == {"wearer", "second"}
    at = np.load(out / "wearer_at_lidar.npz")
    assert at["channels"].shape == (doc["lidar_frames"], 59 * 6) and at["valid"].mean() > 0.9
    capsys.readouterr()
    assert main(["eval", str(out), "--gt", str(sim_capture), "--json", "--no-progress"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert max(report["sync_error_s"].values()) <= 0.002
    assert report["calib"]["gravity_error_deg"] < 0.5
    assert "persons" not in report

    # the true motion, moved into W and written as a method's result: its errors are the calibration's alone
    truth_result(sim_capture, out, doc).save(out)
    capsys.readouterr()
    assert main(["eval", str(out), "--gt", str(sim_capture), "--json", "--no-progress"]) == 0
    m = json.loads(capsys.readouterr().out)["persons"]["wearer"]["truth"]
    assert m["mpjpe_m"] < 0.02 and m["per_vertex_m"] < 0.02
    assert m["gle_m"] < 2.0 and m["cd_foot_m"] < 0.03 and m["l_coll_m"] < 1.0 and 0.1 < m["acc_mps2"] < 10.0
    assert main(["eval", str(out), "--gt", str(sim_capture), "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "sync error wearer" in text and "wearer truth" in text and "mpjpe" in text


def truth_result(sim_capture: Path, out: Path, sync_doc: dict):
    """The simulator's wearer at the LiDAR frame times, carried into the calibrated W (tests only)."""
    import torch

    from hisc4d.body.layer import BodyModel
    from hisc4d.metrics.results import PersonResult

    gt = np.load(sim_capture / "gt.npz")
    calib = json.loads((out / "calib.json").read_text())
    w_from_sim = np.array(calib["world_T_lidar0"]) @ np.linalg.inv(gt["frame_world_T_lidar"][0])
    t0 = float(gt["sensor_clock_start_ns"]) * 1e-9
    lidar_t = np.load(out / "wearer_at_lidar.npz")["lidar_time_s"]
    idx = np.clip(np.round((lidar_t - t0) * 100).astype(int), 0, len(gt["times_s"]) - 1)
    poses, trans = gt["wearer_poses"][idx].copy(), gt["wearer_trans"][idx]
    r = w_from_sim[:3, :3]
    poses[:, :3] = (Rotation.from_matrix(r) * Rotation.from_rotvec(poses[:, :3])).as_rotvec()
    body = BodyModel.load(dtype=torch.float64)
    with torch.no_grad():
        j0 = body(torch.zeros(1, 72, dtype=torch.float64), torch.as_tensor(gt["wearer_betas"])).joints[0, 0].numpy()
    trans = (trans + j0) @ r.T + w_from_sim[:3, 3] - j0
    # the 100 Hz sample nearest each frame: within 5 ms of the frame's time
    return PersonResult("wearer", "truth", gt["times_s"][idx] + t0, poses, trans, gt["wearer_betas"],
                        np.ones(len(idx), bool))


def test_hisc4d_sync_without_a_trajectory_says_what_to_give(sim_capture, tmp_path, capsys):
    assert main(["sync", str(sim_capture), "-o", str(tmp_path), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "no LiDAR trajectory" in err and "--trajectory" in err and err.count("\n") == 1


def _jump_windows(times: np.ndarray, sim_capture: Path, half_s: float = 0.35) -> np.ndarray:
    gt = np.load(sim_capture / "gt.npz")
    t0 = float(gt["sensor_clock_start_ns"]) * 1e-9
    apexes = np.concatenate([np.ravel(gt["start_jump_apex_s"]), np.ravel(gt["end_jump_apex_s"])]) + t0
    return np.any(np.abs(times[:, None] - apexes[None, :]) <= half_s, axis=1)


def _height_error_rms_m(traj, truth, near: np.ndarray) -> float:
    e = traj.positions[near, 2] - np.interp(traj.times_s[near], truth.times_s, truth.positions[:, 2])
    return float(np.sqrt(np.mean((e - e.mean()) ** 2)))


def test_jump_scans_take_out_a_front_ends_lag_through_the_jumps(sim_capture):
    # A filter's lag: the true heights 20 ms late, centimetres off where the head moves fastest (measured: 28.9 mm
    # RMS within 0.35 s of the apexes, 9.5 mm after).
    truth = gt_trajectory(sim_capture)
    late = np.interp(truth.times_s - 0.02, truth.times_s, truth.positions[:, 2])
    lagged = Trajectory(truth.times_s, np.column_stack([truth.positions[:, :2], late]), truth.quaternions, "lagged")
    apexes = [a.time_s for a in find_apexes(lagged.times_s, lagged.positions[:, 2], JumpParams())]
    result = refine_jump_poses(sim_capture, lagged, apexes)
    near = _jump_windows(truth.times_s, sim_capture)
    assert result.registered >= near.sum() and result.kept == 0 and result.jumps_without_reference == 0
    before, after = _height_error_rms_m(lagged, truth, near), _height_error_rms_m(result.trajectory, truth, near)
    assert before > 0.02 and after < 0.5 * before, (before, after)
    far = ~_jump_windows(truth.times_s, sim_capture, half_s=2.0)
    assert np.array_equal(result.trajectory.positions[far], lagged.positions[far])


def test_sync_with_the_device_odometry_is_at_most_2_ms(sim_capture, tmp_path):
    cap = open_capture(sim_capture)
    run_odometry(sim_capture, find_capture(sim_capture), tmp_path / "odom.tum")
    result = sync_capture(cap, read_tum(tmp_path / "odom.tum"))
    assert result.jump_scans_registered >= 60 and result.trajectory_source == str(tmp_path / "odom.tum")
    for role in ("wearer", "second"):
        err = sync_error_s(result.performers[role].clock, true_clock(sim_capture, role),
                           cap.performers[role].mocap_time_s)
        assert err <= 0.002, f"{role}: {err * 1e3:.2f} ms"

"""A short simulated capture end to end: the log decodes with the project's own decoder, and the ground truth is
consistent with what the LiDAR saw."""

from __future__ import annotations

import numpy as np
import open3d as o3d
import pytest
import torch

from hisc4d.body.layer import BodyModel
from hisc4d.io.lcmlog import LcmLogReader
from hisc4d.io.ouster.frames import LidarFrame
from hisc4d.io.ouster.metadata import load_metadata
from hisc4d.io.ouster.source import DecodeStats, iter_decode
from hisc4d.io.ouster.xyz import cartesian, make_xyz_lut
from hisc4d.sim.capture import HEAD, person_pose_function
from hisc4d.sim.scenes import make_scene

DURATION_S = 20.0
SEED = 0


@pytest.fixture(scope="module")
def capture(sim_gym20):
    return sim_gym20


@pytest.fixture(scope="module")
def decoded(capture):
    info = load_metadata(capture / "ouster.json")
    stats = DecodeStats()
    frames = [f for f in iter_decode(capture / "capture.lcm", info, stats) if isinstance(f, LidarFrame)]
    return info, frames, stats


def test_log_holds_every_stream_and_decodes(capture, decoded):
    info, frames, stats = decoded
    gt = np.load(capture / "gt.npz")
    assert stats.damage is None and not stats.rejected
    assert [f.frame_id for f in frames] == gt["frame_id"].tolist()
    assert all(f.complete for f in frames)
    assert abs(len(frames) - DURATION_S * 20) <= 3
    channels = {ev.channel for ev in LcmLogReader(capture / "capture.lcm")}
    assert {"OUSTER_METADATA", "OUSTER_LIDAR", "OUSTER_IMU"} <= channels
    assert stats.imu_packets >= 95 * DURATION_S  # 100 Hz


def test_points_lie_on_the_scene_and_on_the_second_person(capture, decoded):
    info, frames, _ = decoded
    gt = np.load(capture / "gt.npz")
    scene = make_scene("gym", SEED)
    rs = o3d.t.geometry.RaycastingScene()
    rs.add_triangles(o3d.core.Tensor(scene.vertices.astype(np.float32)), o3d.core.Tensor(scene.faces.astype(np.uint32)))
    pose_at = person_pose_function(gt["times_s"], gt["world_T_lidar_100hz"])
    lut = make_xyz_lut(info)
    counts = gt["second_visible_counts"]
    starts = np.concatenate([[0], np.cumsum(counts)])
    body = BodyModel.load(dtype=torch.float64)
    checked_second = 0
    for k in (len(frames) // 3, len(frames) - 5):
        xyz = cartesian(frames[k].range, lut)  # (H, W, 3) sensor frame
        poses = pose_at(gt["frame_column_times_s"][k])  # per column: the deskew the ground truth allows
        world = np.einsum("wij,hwj->hwi", poses[:, :3, :3], xyz) + poses[:, :3, 3]
        hit = frames[k].range > 0
        second = np.zeros(hit.size, bool)
        second[gt["second_visible_pixels"][starts[k] : starts[k + 1]]] = True
        second = second.reshape(hit.shape)
        d = rs.compute_distance(o3d.core.Tensor(world[hit & ~second].astype(np.float32))).numpy()
        assert np.median(d) < 0.03 and np.mean(d < 0.1) > 0.9  # range noise 2 cm; the rest is the wearer
        if second.any():
            t = gt["frame_column_times_s"][k][len(gt["frame_column_times_s"][k]) // 2]
            i = int(np.clip(np.searchsorted(gt["times_s"], t), 0, len(gt["times_s"]) - 1))
            out = body(torch.as_tensor(gt["second_poses"][i : i + 1]), torch.as_tensor(gt["second_betas"]),
                       torch.as_tensor(gt["second_trans"][i : i + 1]))
            v = (out.vertices[0] + float(gt["second_clothing_offset_m"]) * out.vertex_normals[0]).numpy()
            bs = o3d.t.geometry.RaycastingScene()
            bs.add_triangles(o3d.core.Tensor(v.astype(np.float32)),
                             o3d.core.Tensor(body.faces.numpy().astype(np.uint32)))
            db = bs.compute_distance(o3d.core.Tensor(world[second].astype(np.float32))).numpy()
            assert np.median(db) < 0.03
            checked_second += 1
    assert checked_second >= 1


def test_lidar_rides_on_the_head_through_the_fixed_mount(capture):
    gt = np.load(capture / "gt.npz")
    body = BodyModel.load(dtype=torch.float64)
    idx = np.arange(0, len(gt["times_s"]), 97)
    out = body(torch.as_tensor(gt["wearer_poses"][idx]), torch.as_tensor(gt["wearer_betas"]),
               torch.as_tensor(gt["wearer_trans"][idx]))
    head = np.tile(np.eye(4), (len(idx), 1, 1))
    head[:, :3, :3] = out.joint_rotations[:, HEAD].numpy()
    head[:, :3, 3] = out.joints[:, HEAD].numpy()
    assert np.abs(head @ gt["head_T_lidar"] - gt["world_T_lidar_100hz"][idx]).max() < 1e-4


def test_both_suits_stream_as_pn_studio_in_time_order(capture):
    from hisc4d.mocap.bvh import read_bvh
    from hisc4d.mocap.pns_datagram import PnsPacket, decode_datagram
    from hisc4d.msgs import mocap_datagram_t

    per_avatar: dict[str, list[int]] = {}
    last = -1
    for ev in LcmLogReader(capture / "capture.lcm"):
        assert ev.timestamp_us >= last  # one receiver's log: events in the order they arrived
        last = ev.timestamp_us
        if ev.channel != "MOCAP":
            continue
        m = mocap_datagram_t.decode(ev.data)
        packet = decode_datagram(m.data)
        assert isinstance(packet, PnsPacket) and packet.values.shape == (354,)
        assert packet.header.avatar_name == m.avatar_name
        per_avatar.setdefault(m.avatar_name, []).append(m.frame_index)
    assert set(per_avatar) == {"wearer", "second"}
    for frames in per_avatar.values():
        assert len(frames) > 0.9 * 100 * DURATION_S  # 100 Hz, a few frames dropped as a suit drops them
    for name in ("wearer", "second"):
        bvh = read_bvh(capture / f"{name}.bvh")
        assert len(bvh.joints) == 59 and abs(bvh.frame_rate - 100.0) < 1e-6


def test_no_body_sinks_into_the_floor(capture):
    from hisc4d.sim.scenes import floor_height

    gt = np.load(capture / "gt.npz")
    scene = make_scene("gym", SEED)
    body = BodyModel.load(dtype=torch.float64)
    idx = np.arange(0, len(gt["times_s"]), 50)
    for who in ("wearer", "second"):
        out = body(torch.as_tensor(gt[f"{who}_poses"][idx]), torch.as_tensor(gt[f"{who}_betas"]),
                   torch.as_tensor(gt[f"{who}_trans"][idx]))
        v = out.vertices.numpy().reshape(-1, 3)
        floor = floor_height(scene, np.column_stack([v[:, :2], np.zeros(len(v))]))
        below = v[:, 2] - floor
        assert np.nanmin(below) > -0.01, who  # no vertex more than 1 cm under the floor beneath it


def test_imu_feels_the_heads_own_acceleration(capture):
    """The accelerometer's specific force has the magnitude |a - g| of the LiDAR's true motion (a walking head:
    a few m/s^2 around gravity), not the kinks of the sampled trajectory."""
    from hisc4d.io.ouster.source import ImuBatch

    info = load_metadata(capture / "ouster.json")
    batches = [b for b in iter_decode(capture / "capture.lcm", info) if isinstance(b, ImuBatch)]
    ts = np.concatenate([b.ts for b in batches]).astype(np.float64)
    accel = np.concatenate([b.accel for b in batches])
    gt = np.load(capture / "gt.npz")
    t = (ts - float(gt["sensor_clock_start_ns"])) * 1e-9
    times, position = gt["times_s"], gt["world_T_lidar_100hz"][:, :3, 3]
    dt = times[1] - times[0]
    a = np.zeros_like(position)
    a[1:-1] = (position[2:] - 2 * position[1:-1] + position[:-2]) / dt**2
    a[:, 2] += 9.80665
    inside = (t > times[1]) & (t < times[-2])
    truth = np.stack([np.interp(t[inside], times, np.linalg.norm(a, axis=1))], axis=1)[:, 0]
    measured = np.linalg.norm(accel[inside], axis=1)
    assert np.median(np.abs(measured - 9.80665)) < 3.0
    assert np.median(np.abs(measured - truth)) < 1.0

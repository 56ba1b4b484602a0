"""A whole simulated capture: scene, two people, the helmet LiDAR and its IMU, written as the rig would record it
plus the ground truth (docs/simulation.md).

The pieces: scenes.py (the world), motion.py (both people, SMPL at 100 Hz), lidar.py (per-column ray casting),
io/ouster/encode.py (real packets). This module only wires them and writes the files.
"""

from __future__ import annotations

import json
from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import open3d as o3d
import torch
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation, Slerp
from tqdm import tqdm

from hisc4d.body.layer import BodyModel
from hisc4d.errors import HiscError
from hisc4d.io.capture_log import CaptureLogWriter
from hisc4d.io.ouster.encode import sensor_info_for_simulation
from hisc4d.io.pcap import PcapWriter
from hisc4d.paths import COMMON_DIR
from hisc4d.sim.lidar import (LidarNoise, column_times, frame_packets, imu_packets, run_ahead, simulate_frames,
                              simulate_imu)
from hisc4d.mocap.bvh import write_bvh
from hisc4d.mocap.pns_datagram import encode_binary
from hisc4d.sim.motion import PersonMotion, inertial_suit_errors, pn_studio_frames, script_capture
from hisc4d.sim.scenes import Scene, floor_height, make_scene, top_view_png, write_ply

RIG_FILE = COMMON_DIR / "config" / "rig.json"
HEAD = 15  # SMPL joint index
BODY_ID_BASE = 1 << 40  # hit ids of body triangles: BODY_ID_BASE * (person + 1) + triangle
SENSOR_CLOCK_START_NS = 1_234_000_000_000  # the Ouster counts from its power-on, not from the capture
HOST_REALTIME_START_NS = 1_765_600_000_000_000_000
HOST_MONO_START_NS = 5_000_000_000_000
METADATA_EVERY_S = 10.0


@dataclass
class SimResult:
    out_dir: Path
    frames: int
    lidar_packets: int
    imu_packets: int
    duration_s: float
    mocap_frames: dict


def head_T_lidar(rig: dict) -> np.ndarray:
    """The sensor frame in the SMPL head joint's frame (+Y up, +Z forward): its spin axis tilted forward-down."""
    mount = rig["lidar_mount"]
    tilt = np.radians(mount["tilt_down_deg"])
    c, s = np.cos(tilt), np.sin(tilt)
    t = np.eye(4)
    t[:3, 0] = (0.0, -s, c)  # sensor +X: forward, pitched down with the tilt
    t[:3, 1] = (1.0, 0.0, 0.0)  # sensor +Y: the wearer's left
    t[:3, 2] = (0.0, c, s)  # sensor +Z: the spin axis, leaning forward
    t[:3, 3] = (0.0, mount["above_head_joint_m"], mount["forward_of_head_joint_m"])
    return t


def person_pose_function(times: np.ndarray, world_T: np.ndarray):
    """world_T (N, 4, 4) sampled at times -> a function of any times (slerp and linear interpolation)."""
    slerp = Slerp(times, Rotation.from_matrix(world_T[:, :3, :3]))

    def pose_at(t):
        t = np.clip(np.atleast_1d(np.asarray(t, np.float64)), times[0], times[-1])
        out = np.tile(np.eye(4), (len(t), 1, 1))
        out[:, :3, :3] = slerp(t).as_matrix()
        for k in range(3):
            out[:, k, 3] = np.interp(t, times, world_T[:, k, 3])
        return out

    return pose_at


def frame_sample(times: np.ndarray, column_times_s: np.ndarray) -> int:
    """Bodies move little within one 50 ms frame: posed once, at the 100 Hz sample of the frame's middle."""
    t = float(column_times_s[len(column_times_s) // 2])
    return int(np.clip(np.searchsorted(times, t), 0, len(times) - 1))


class BodyScene:
    """The static scene (built once) and both bodies (re-posed every LiDAR frame), cast against together."""

    CHUNK = 64  # bodies are posed this many frames at a time: one batched forward pass instead of many

    def __init__(self, scene: Scene, body: BodyModel, people: list[PersonMotion], times: np.ndarray,
                 clothing_offset_m: list[float], frame_samples: np.ndarray | None = None):
        self.static = o3d.t.geometry.RaycastingScene()
        self.static.add_triangles(o3d.core.Tensor(scene.vertices.astype(np.float32)),
                                  o3d.core.Tensor(scene.faces.astype(np.uint32)))
        self.body, self.people, self.times = body, people, times
        self.offset = clothing_offset_m
        # The 100 Hz samples the frames will ask for (frame_sample), posed CHUNK at a time; default: all.
        self.frame_samples = np.unique(frame_samples) if frame_samples is not None else np.arange(len(times))
        self.faces = o3d.core.Tensor(body.faces.numpy().astype(np.uint32))
        self.dynamic = None
        self._cache: dict[int, list[np.ndarray]] = {}

    def _posed(self, i: int) -> list[np.ndarray]:
        """Both bodies' vertices at 100 Hz sample i (clothes over the skin of the second person)."""
        if i not in self._cache:
            self._cache.clear()
            at = int(np.searchsorted(self.frame_samples, i))
            idx = self.frame_samples[at : at + self.CHUNK]
            if len(idx) == 0 or idx[0] != i:
                idx = np.array([i])
            per_person = []
            with torch.no_grad():
                for p, person in enumerate(self.people):
                    out = self.body(torch.as_tensor(person.poses[idx], dtype=torch.float32),
                                    torch.as_tensor(person.betas, dtype=torch.float32),
                                    torch.as_tensor(person.trans[idx], dtype=torch.float32))
                    v = out.vertices
                    if self.offset[p]:
                        v = v + self.offset[p] * out.vertex_normals
                    per_person.append(v.numpy())
            for k, j in enumerate(idx):
                self._cache[int(j)] = [v[k] for v in per_person]
        return self._cache[i]

    def place_bodies(self, frame_start_s: float, column_times_s: np.ndarray) -> None:
        self.dynamic = o3d.t.geometry.RaycastingScene()
        for v in self._posed(frame_sample(self.times, column_times_s)):
            self.dynamic.add_triangles(o3d.core.Tensor(np.ascontiguousarray(v, np.float32)), self.faces)

    def raycast(self, origins: np.ndarray, directions: np.ndarray):
        # The wearer's own body surrounds the sensor, so any ray may hit a body: every ray is cast against the two
        # bodies too (their small BVH rejects a miss faster than a bounding-box pre-test could in numpy).
        rays = o3d.core.Tensor(np.concatenate([origins, directions], axis=1, dtype=np.float32))
        a, b = self.static.cast_rays(rays), self.dynamic.cast_rays(rays)
        ta, tb = a["t_hit"].numpy(), b["t_hit"].numpy()
        closer = np.flatnonzero(tb < ta)
        hit = a["primitive_ids"].numpy().astype(np.int64)
        body = b["geometry_ids"].numpy()[closer].astype(np.int64) + 1
        hit[closer] = BODY_ID_BASE * body + b["primitive_ids"].numpy()[closer]
        distance = ta.astype(np.float64)
        distance[closer] = tb[closer]
        return distance, hit


def pn_studio_streams(out: Path, rig: dict, people: list[PersonMotion], body: BodyModel, rate_hz: float,
                      seed: int) -> tuple[list, dict]:
    """Both suits as PN Studio broadcasts them (binary BVH datagrams with displacement, one port, told apart by
    avatar index and name), as (receive time, avatar, name, frame index, datagram) events, and each performer's
    BVH file as Axis Studio exports it. The suits see the people with their own errors and their own clock
    (inertial_suit_errors)."""
    events, sent = [], {}
    for person, performer in zip(people, rig["performers"]):
        suit = inertial_suit_errors(person, rate_hz, seed + 17 * (performer["avatar_index"] + 1))
        bvh = pn_studio_frames(suit.poses, suit.trans, suit.betas, body, rate_hz)
        write_bvh(bvh, out / f"{performer['name']}.bvh")
        order = np.argsort(suit.receive_time_s, kind="stable")
        count = 0
        for k in order:
            if not suit.valid[k]:
                continue
            frame_index = int(suit.frame_index[k]) % (1 << 32)  # the suit's counter, as the u32 it is sent in
            datagram = encode_binary(bvh.motion[k], performer["avatar_index"], performer["name"], frame_index)
            events.append((float(suit.receive_time_s[k]), performer["avatar_index"], performer["name"],
                           frame_index, datagram))
            count += 1
        sent[performer["name"]] = {"frames": count, "clock_offset_s": suit.clock.offset_s,
                                   "clock_rate": suit.clock.rate}
    events.sort(key=lambda e: e[0])
    return events, sent


def route_prefix(points: np.ndarray, length_m: float) -> np.ndarray:
    """The route's first `length_m` metres, out and back along the same clear path (a short capture cannot
    walk the whole scene)."""
    seg = np.linalg.norm(np.diff(points[:, :2], axis=0), axis=1)
    k = int(np.searchsorted(np.cumsum(seg), length_m)) + 1
    out = points[: max(k, 2)]
    return np.vstack([out, out[-2::-1]])


FLOOR_QUERY_CHUNK = 1 << 20

def scene_floor(scene: Scene):
    """floor_under(x, y, near_z=None) -> the scene's floor height, for script_capture."""
    route_tree = cKDTree(scene.route.points[:, :2])

    def floor_under(x, y=None, near_z=None):
        xy = np.atleast_2d(np.asarray(x, np.float64)) if y is None else np.column_stack([np.ravel(x), np.ravel(y)])
        # The storey under a point: the one the walker is on (near_z), else the nearest route point's.
        z = np.ravel(near_z) if near_z is not None else scene.route.points[route_tree.query(xy)[1], 2]
        z = np.broadcast_to(z, (len(xy),))
        out = np.empty(len(xy))
        for a in range(0, len(xy), FLOOR_QUERY_CHUNK):  # the soles of a long capture are tens of millions
            b = a + FLOOR_QUERY_CHUNK
            h = floor_height(scene, np.column_stack([xy[a:b], z[a:b]]))
            out[a:b] = np.where(np.isnan(h), z[a:b], h)  # off the floor (under furniture, past a wall): the level
        return out

    return floor_under


def _script_within(scene: Scene, floor_under, duration_s: float, seed: int, body: BodyModel):
    """The protocol on as much of the route as the duration allows at a comfortable walking pace."""
    full = np.linalg.norm(np.diff(scene.route.points[:, :2], axis=0), axis=1).sum()
    length = full
    obstacles = o3d.t.geometry.RaycastingScene()  # what is not floor: the side-by-side walk keeps clear of it
    solid = ~scene.walkable_mask | (scene.face_normals()[:, 2] < 0.5)
    obstacles.add_triangles(o3d.core.Tensor(scene.vertices.astype(np.float32)),
                            o3d.core.Tensor(scene.faces[solid].astype(np.uint32)))

    def clearance(points):
        return obstacles.compute_distance(o3d.core.Tensor(np.asarray(points, np.float32))).numpy()

    for _ in range(12):
        route = scene.route.points if length >= full else route_prefix(scene.route.points, length / 2)
        try:
            return script_capture(route, floor_under, scene.start.position[:2], scene.start.yaw, duration_s, seed,
                                  body=body, clearance=clearance)
        except ValueError:
            length *= 0.7  # too far for the time: walk less of the route
    raise HiscError(f"sim: {duration_s:.0f} s is too short for the capture protocol in {scene.name}")


def simulate_capture(scene_name: str, duration_s: float, seed: int, out_dir: str | Path,
                     progress: bool = True, pcap: bool = True) -> SimResult:
    """The capture in out_dir (docs/simulation.md). Without `pcap` the lidar datagrams go to the log only (half
    the disk); an ouster.pcap left in out_dir by an earlier run is removed, so that the folder holds one capture."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if not pcap:
        (out / "ouster.pcap").unlink(missing_ok=True)
    rng = np.random.default_rng(seed)
    rig = json.loads(RIG_FILE.read_text())
    scene = make_scene(scene_name, seed)

    floor_under = scene_floor(scene)
    body = BodyModel.load(dtype=torch.float32)
    motion = _script_within(scene, floor_under, duration_s, seed, body)
    people = [motion.wearer, motion.second]
    times = motion.times_s

    meta_text, info = sensor_info_for_simulation(COMMON_DIR / "config" / rig["ouster_metadata"], rig["lidar_mode"])
    (out / "ouster.json").write_text(meta_text)

    # The LiDAR rides on the head: head joint pose at 100 Hz, then the fixed mount.
    with torch.no_grad():
        head = []
        for start in range(0, len(times), 500):
            o = body(torch.as_tensor(motion.wearer.poses[start : start + 500]), torch.as_tensor(motion.wearer.betas),
                     torch.as_tensor(motion.wearer.trans[start : start + 500]))
            w = np.tile(np.eye(4), (o.joints.shape[0], 1, 1))
            w[:, :3, :3] = o.joint_rotations[:, HEAD].numpy()
            w[:, :3, 3] = o.joints[:, HEAD].numpy()
            head.append(w)
    world_T_head = np.concatenate(head)
    world_T_lidar = world_T_head @ head_T_lidar(rig)
    lidar_pose_at = person_pose_function(times, world_T_lidar)

    n_frames = int(np.floor((times[-1] - times[0]) * info.fps)) - 1
    frame_samples = [frame_sample(times, column_times(info, float(times[0]) + k / info.fps)) for k in range(n_frames)]
    bodies = BodyScene(scene, body, people, times, clothing_offset_m=[0.0, float(rng.uniform(0.01, 0.03))],
                       frame_samples=np.array(frame_samples))
    frame_poses, frame_ids, frame_times, second_visible, wearer_visible = [], [], [], [], []
    lidar_count = imu_count = 0
    # The pose is linear between the body samples: differencing over one sample step gives the motion's own
    # acceleration, a shorter step would see only the kinks at the samples (ten times too large).
    imu = simulate_imu(info, lidar_pose_at, float(times[0]) + 0.01, float(times[-1] - times[0]) - 0.02, rng=rng,
                       accel_bias_mps2=rng.normal(0, 0.05, 3), gyro_bias_rps=rng.normal(0, 0.002, 3),
                       differentiation_step_s=1.0 / motion.rate_hz, timestamp_offset_ns=SENSOR_CLOCK_START_NS)
    mocap_events, suits = pn_studio_streams(out, rig, people, body, motion.rate_hz, seed)
    # Everything that is not lidar, in time order, written between the lidar packets as a receiver logs it.
    others = sorted([(float(t), "imu", p) for t, p in zip(imu.time_s, imu_packets(imu))]
                    + [(e[0], "mocap", e) for e in mocap_events], key=lambda e: e[0])
    with (PcapWriter(out / "ouster.pcap") if pcap else nullcontext()) as pcap_file, \
            CaptureLogWriter(out / "capture.lcm") as log:
        next_other = 0

        def write_others_until(t_limit: float) -> None:
            nonlocal next_other, imu_count
            while next_other < len(others) and others[next_other][0] <= t_limit:
                t, kind, item = others[next_other]
                mono, real = host_times(t)
                if kind == "imu":
                    log.imu(item, info.udp_port_imu, mono, real)
                    if pcap_file is not None:  # a sensor's pcap holds both of its streams
                        pcap_file.write(real, 7503, info.udp_port_imu, item)
                    imu_count += 1
                else:
                    log.mocap(item[4], rig["pnstudio_port"], mono, real, item[1], item[2], item[3])
                next_other += 1

        last_arrival = [0]

        def host_times(t):
            # Kernel receive 20-300 us after the event, in the order the datagrams arrive at the one socket.
            arrival = max(int(t * 1e9) + int(rng.uniform(20_000, 300_000)), last_arrival[0] + 1000)
            last_arrival[0] = arrival
            return HOST_MONO_START_NS + arrival, HOST_REALTIME_START_NS + arrival

        mono, real = host_times(float(times[0]))
        log.metadata(meta_text, mono, real, serial=str(info.serial), init_id=info.init_id)  # fetched before the start
        next_meta = float(times[0]) + METADATA_EVERY_S
        # Three stages in three threads, each a frame ahead of the next (Open3D and numpy work without the GIL):
        # casting, measuring and encoding, logging here. The frames draw their noise from a generator of their own.
        frames = simulate_frames(info, lidar_pose_at, bodies.raycast, t_start=float(times[0]), n_frames=n_frames,
                                 rng=rng.spawn(1)[0], noise=LidarNoise(), first_frame_id=int(rng.integers(0, 65536)),
                                 timestamp_offset_ns=SENSOR_CLOCK_START_NS, before_frame=bodies.place_bodies,
                                 cast_ahead=True)
        encoded = run_ahead((frame, frame_packets(info, frame)) for frame in frames)
        for frame, packets in tqdm(encoded, total=n_frames, desc=f"simulating {scene_name}", unit="frame",
                                   disable=not progress):
            t_first = float(frame.column_time_s[0])
            if t_first >= next_meta:
                write_others_until(t_first)
                mono, real = host_times(t_first)
                log.metadata(meta_text, mono, real, serial=str(info.serial), init_id=info.init_id)
                next_meta += METADATA_EVERY_S
            for c, packet in zip(range(0, info.columns_per_frame, info.columns_per_packet), packets):
                t = float(frame.column_time_s[min(c + info.columns_per_packet - 1, info.columns_per_frame - 1)])
                write_others_until(t)
                mono, real = host_times(t)
                if pcap_file is not None:
                    pcap_file.write(real, 7502, info.udp_port_lidar, packet)
                log.lidar(packet, info.udp_port_lidar, mono, real)
                lidar_count += 1
            frame_poses.append(frame.world_T_sensor[-1])
            frame_ids.append(frame.frame_id)
            frame_times.append(frame.column_time_s)
            second_visible.append(np.flatnonzero(frame.hit_id // BODY_ID_BASE == 2))
            wearer_visible.append(np.flatnonzero(frame.hit_id // BODY_ID_BASE == 1))
        write_others_until(float("inf"))

    write_ply(scene, out / "scene.ply")
    top_view_png(scene, out / "top_view.png",
                 extra_paths=[motion.wearer.pelvis[:, :2], motion.second.pelvis[:, :2]])
    np.savez_compressed(
        out / "gt.npz",
        scene=np.array(scene_name), seed=np.array(seed), rate_hz=np.array(motion.rate_hz), times_s=times,
        wearer_poses=motion.wearer.poses, wearer_trans=motion.wearer.trans, wearer_betas=motion.wearer.betas,
        second_poses=motion.second.poses, second_trans=motion.second.trans, second_betas=motion.second.betas,
        second_clothing_offset_m=np.array(bodies.offset[1]),
        world_T_lidar_100hz=world_T_lidar, head_T_lidar=head_T_lidar(rig),
        frame_id=np.array(frame_ids, np.int64), frame_world_T_lidar=np.array(frame_poses),
        frame_column_times_s=np.array(frame_times),
        sensor_clock_start_ns=np.array(SENSOR_CLOCK_START_NS),
        start_jump_apex_s=np.array(motion.start_jump_apex_s), end_jump_apex_s=np.array(motion.end_jump_apex_s),
        # lidar_time = offset + mocap_time * rate, per suit
        wearer_mocap_clock=np.array([suits["wearer"]["clock_offset_s"], suits["wearer"]["clock_rate"]]),
        second_mocap_clock=np.array([suits["second"]["clock_offset_s"], suits["second"]["clock_rate"]]),
        # Pixels (row * W + column) of each frame whose return is on the second person: a flat list and
        # per-frame counts, so the file loads without pickles.
        second_visible_pixels=np.concatenate(second_visible) if second_visible else np.zeros(0, np.int64),
        second_visible_counts=np.array([len(v) for v in second_visible], np.int64),
        wearer_visible_pixels=np.concatenate(wearer_visible) if wearer_visible else np.zeros(0, np.int64),
        wearer_visible_counts=np.array([len(v) for v in wearer_visible], np.int64),
    )
    return SimResult(out, len(frame_ids), lidar_count, imu_count, float(times[-1] - times[0]), suits)

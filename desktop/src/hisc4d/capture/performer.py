"""One performer's inertial motion as a BVH (skeleton + channels per frame) with each frame's time on the suit's
own clock: frame index / rate for PN Studio broadcasts (so dropped frames leave gaps), row / rate for a BVH file."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hisc4d.mocap.bvh import Bvh, Joint, forward_kinematics

AXIS_UNIT_M = 0.01  # Axis Studio / PN Studio positions are centimetres
PN_CHANNELS = ("Xposition", "Yposition", "Zposition", "Yrotation", "Xrotation", "Zrotation")


@dataclass
class PerformerMotion:
    name: str                        # the role: "wearer" (carries the LiDAR) or "second"
    bvh: Bvh                         # skeleton and (N, channels) motion, cm and degrees, Y up
    mocap_time_s: np.ndarray         # (N,) suit clock
    frame_index: np.ndarray          # (N,) int64, the suit's frame counter (row number for a BVH file)
    receive_host_ns: np.ndarray | None = None  # (N,) when the host received each frame (device logs)
    source: str = ""
    avatar: str = ""                 # the sender's avatar name / the BVH file name

    @property
    def frames(self) -> int:
        return self.bvh.frame_count

    @property
    def rate_hz(self) -> float:
        return self.bvh.frame_rate

    def dropped_frames(self) -> int:
        """Frames the counter skipped (lost on the radio or the network)."""
        if len(self.frame_index) < 2:
            return 0
        return int(np.sum(np.maximum(np.diff(self.frame_index) - 1, 0)))

    def hips_height_m(self) -> np.ndarray:
        """The root joint's height (Y) in metres: its Y position channel, or its offset when it has none."""
        root = self.bvh.joints[0]
        y = root.offset[1] * np.ones(self.frames)
        if "Yposition" in root.channels:
            y = self.bvh.channels(0)[:, root.channels.index("Yposition")]
        return np.asarray(y, np.float64) * AXIS_UNIT_M

    def sensor_position_m(self, head_T_sensor_m) -> np.ndarray | None:
        """(N, 3) where the suit's skeleton puts a point fixed to its head (the LiDAR: the rig file's mount, head
        frame +X left, +Y up, +Z forward), metres, the suit's Y-up world; None without a Head joint."""
        if "Head" not in self.bvh.names:
            return None
        head = self.bvh.names.index("Head")
        offset = np.asarray(head_T_sensor_m, np.float64)
        out = np.empty((self.frames, 3))
        for a in range(0, self.frames, 5000):  # in chunks: every joint's rotations of a long capture are big
            pose = forward_kinematics(self.bvh, slice(a, a + 5000), scale=AXIS_UNIT_M)
            out[a:a + 5000] = pose.positions[:, head] + np.einsum("fab,b->fa", pose.rotations[:, head], offset)
        return out


def unwrap_u32(counter: np.ndarray) -> np.ndarray:
    """A u32 frame counter made monotonic: the first value read as a signed 32-bit number (a suit that started before
    the capture counts from below zero, as the simulator's do), later ones by their wrapped differences."""
    c = np.asarray(counter, np.int64) % (1 << 32)
    if c.size == 0:
        return c
    first = c[0] - (1 << 32) if c[0] >= (1 << 31) else c[0]
    steps = (np.diff(c) + (1 << 31)) % (1 << 32) - (1 << 31)
    return first + np.concatenate([[0], np.cumsum(steps)])


def pn_hierarchy() -> list[tuple[str, int]]:
    """PN Studio's 59-joint skeleton (names and parents) in broadcast order: positions come with displacement, so
    the bone lengths are in the data."""
    from hisc4d.sim.motion import pn_studio_template  # the one definition of the Axis 59-joint hierarchy

    t = pn_studio_template(np.zeros((24, 3)))
    return [(j.name, j.parent) for j in t.joints]


def bvh_of_stream(values: np.ndarray, rate_hz: float, name: str = "<stream>") -> Bvh:
    """A BVH of broadcast frames with displacement (6 values per joint: position cm, rotation YXZ degrees)."""
    hierarchy = pn_hierarchy()
    motion = np.asarray(values, np.float64).reshape(len(values), 6 * len(hierarchy))
    # The bone lengths are in every frame's position values: the rest offsets are their median.
    offsets = np.median(motion.reshape(len(motion), -1, 6)[:, :, :3], axis=0) if len(motion) else np.zeros((59, 3))
    joints = [Joint(n, p, offsets[i], PN_CHANNELS) for i, (n, p) in enumerate(hierarchy)]
    return Bvh(joints, 1.0 / rate_hz, motion, name)

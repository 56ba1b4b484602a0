"""One decoded PN Studio frame read through its skeleton: the root position (cm), each joint's rotation (degrees,
in the skeleton's channel order: YXZ on PN Studio) and the hips height in metres (Y up); as the device's
`PnsFrame` (device/src/mocap/pns_frame.hpp)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from hisc4d.mocap.pns_datagram import PnsPacket


@dataclass(frozen=True)
class PnsSkeleton:
    """What the sender broadcasts. A frame holds, in order: the reference bone (6 floats) when with_reference; then
    with displacement 6 floats per joint (position cm, rotation degrees in channel order); without, 6 for the root
    and 3 (rotation) for every other joint. Rotations are degrees in rotation_order (Axis's setting, YXZ default)."""

    joints: int = 59
    with_displacement: bool = True
    with_reference: bool = False
    rotation_order: str = "YXZ"

    @property
    def value_count(self) -> int:
        if self.joints < 1:
            return 0
        ref = 6 if self.with_reference else 0
        return ref + (6 * self.joints if self.with_displacement else 6 + 3 * (self.joints - 1))

    def fits(self, p: PnsPacket) -> bool:
        h = p.header
        return (self.joints >= 1 and p.values.size == self.value_count
                and h.with_displacement in (None, self.with_displacement)
                and h.with_reference in (None, self.with_reference))

    def split(self, values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """(root position (3,) cm, rotations (joints, 3) degrees in channel order, reference (6,) or None) of the
        values of one frame (or of (N, value_count) frames: leading axes are kept)."""
        v = np.asarray(values)
        if v.shape[-1] != self.value_count:
            raise ValueError(f"PN frame: {v.shape[-1]} values, the skeleton has {self.value_count}")
        ref = v[..., :6] if self.with_reference else None
        body = v[..., 6:] if self.with_reference else v
        if self.with_displacement:
            joints = body.reshape(*body.shape[:-1], self.joints, 6)
            return joints[..., 0, :3], joints[..., 3:], ref
        rest = body[..., 6:].reshape(*body.shape[:-1], self.joints - 1, 3)
        return body[..., :3], np.concatenate([body[..., None, 3:6], rest], axis=-2), ref

    def hips_height_m(self, values: np.ndarray) -> np.ndarray:
        """Root (hips) Y in metres in the world frame, of one frame or (N, value_count) frames: with a reference
        bone (the hips' parent) its position and rotation are applied."""
        root, _, ref = self.split(values)
        root = np.asarray(root, np.float64)
        if ref is None:
            return root[..., 1] / 100.0
        ref = np.asarray(ref, np.float64)
        r = Rotation.from_euler(self.rotation_order.upper(), ref.reshape(-1, 6)[:, 3:], degrees=True).as_matrix()
        world = ref[..., :3] + np.einsum("nab,nb->na", r, root.reshape(-1, 3)).reshape(root.shape)
        return world[..., 1] / 100.0

"""Body-part regions (for the self-penetration term) and the heel and toe vertices of each foot (for contact).

Derived from the skinning weights and the rest pose, so they exist for any SMPL-layout model, official or open.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hisc4d.body.model_file import JOINT_NAMES, ModelFile

# The joint that most moves a vertex decides its part.
PART_OF_JOINT = {
    "pelvis": "torso", "spine1": "torso", "spine2": "torso", "spine3": "torso",
    "left_collar": "torso", "right_collar": "torso",
    "neck": "head", "head": "head",
    "left_shoulder": "left_arm", "left_elbow": "left_arm",
    "right_shoulder": "right_arm", "right_elbow": "right_arm",
    "left_wrist": "left_hand", "left_hand": "left_hand",
    "right_wrist": "right_hand", "right_hand": "right_hand",
    "left_hip": "left_leg", "left_knee": "left_leg",
    "right_hip": "right_leg", "right_knee": "right_leg",
    "left_ankle": "left_foot", "left_foot": "left_foot",
    "right_ankle": "right_foot", "right_foot": "right_foot",
}
PARTS = ("torso", "head", "left_arm", "right_arm", "left_hand", "right_hand", "left_leg", "right_leg",
         "left_foot", "right_foot")
# Pairs of parts that can genuinely collide (neighbours along the chain touch at their joints by design).
PENETRATION_PAIRS = (
    ("left_arm", "torso"), ("right_arm", "torso"), ("left_hand", "torso"), ("right_hand", "torso"),
    ("left_hand", "head"), ("right_hand", "head"), ("left_arm", "right_arm"), ("left_hand", "right_hand"),
    ("left_leg", "right_leg"), ("left_foot", "right_foot"), ("left_foot", "right_leg"),
    ("right_foot", "left_leg"), ("left_hand", "left_leg"), ("right_hand", "right_leg"),
)
HEEL_TOE_FRACTION = 0.25  # the back and front quarter of the foot's length
SOLE_HEIGHT = 0.03        # metres above the lowest foot vertex


@dataclass(frozen=True)
class BodyRegions:
    part_of_vertex: np.ndarray        # (V,) index into PARTS
    parts: dict[str, np.ndarray]      # part name -> vertex indices
    heel: dict[str, np.ndarray]       # "left"/"right" -> vertex indices
    toe: dict[str, np.ndarray]


def body_regions(model: ModelFile) -> BodyRegions:
    owner = np.argmax(model.weights, axis=1)
    part_index = np.array([PARTS.index(PART_OF_JOINT[name]) for name in JOINT_NAMES])
    part_of_vertex = part_index[owner]
    parts = {name: np.flatnonzero(part_of_vertex == i) for i, name in enumerate(PARTS)}
    heel, toe = {}, {}
    v = model.v_template
    for side in ("left", "right"):
        foot = parts[f"{side}_foot"]
        fv = v[foot]
        low = fv[:, 1] < fv[:, 1].min() + SOLE_HEIGHT  # y is up, z forward in the SMPL rest pose
        z = fv[:, 2]
        back = z < z.min() + HEEL_TOE_FRACTION * (z.max() - z.min())
        front = z > z.max() - HEEL_TOE_FRACTION * (z.max() - z.min())
        heel[side] = foot[low & back]
        toe[side] = foot[low & front]
    return BodyRegions(part_of_vertex, parts, heel, toe)

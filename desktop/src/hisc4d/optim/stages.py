"""One window of one person through the three stages: 1 translation, 2 + global rotation, 3 + all joints.

One Adam for the window on the translation T, then also a world-frame correction of the global rotation R, then
also the joint rotations theta (each stage adds its variables; those already optimized keep their moments). The
first `fixed` frames of a window are the previous window's result and stay as they are: the smoothness terms across
them join the windows without a seam.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from hisc4d.optim import physical, scene, self_terms, smooth
from hisc4d.optim.config import OptimConfig
from hisc4d.optim.kinematics import HEAD, BodyKinematics, PerFrameSkin, place, root_rotation, skin_world
from hisc4d.optim.lidar_view import (FrameTree, nearest_in_frame, pack, visible_at_lidar_resolution,
                                     visible_from_the_sensor)
from hisc4d.optim.scene_field import SceneField
from hisc4d.optim.subsets import LossVertices

SKIN_CHUNK = 100  # frames skinned at once when the whole mesh is needed


@dataclass
class WindowInput:
    """One window of one person, tensors on the optimization device."""
    trans: torch.Tensor             # (k, 3) initial translation
    rotation: torch.Tensor          # (k, 3, 3) initial global rotation
    body_pose: torch.Tensor         # (k, 69) initial joint rotations
    imu_body_pose: torch.Tensor     # (k, 69) the suit's joint rotations (L_prior)
    fixed: int = 0                  # leading frames held as given
    lidar_position: torch.Tensor | None = None   # (k, 3) the worn LiDAR (L_l2h)
    lidar_to_head: torch.Tensor | None = None    # (3,) t_hl
    points: torch.Tensor | None = None           # (k, m, 3) human points (L_v2p, L_p2m)
    points_mask: torch.Tensor | None = None
    viewer_T: np.ndarray | None = None           # (k, 4, 4) the LiDAR that saw the points
    viewer_beams_deg: np.ndarray | None = None   # its beams' altitudes (calibration); None: the z-buffer of the config
    points_scene_margin_m: float | None = None   # the points hold no return this near the scene (the tracker's crop)


@dataclass
class WindowResult:
    trans: np.ndarray       # (k, 3)
    rotation: np.ndarray    # (k, 3, 3)
    body_pose: np.ndarray   # (k, 69)
    losses: list[dict[str, float]] = field(default_factory=list)  # the weighted terms at each stage's end


class WindowProblem:
    """The loss of one window. Each term skins only the vertices it needs, as one matrix product per vertex set
    (`kinematics.skin_world`): the feet and the L_coll vertices near the scene (one field lookup), the L_pen regions
    with their normals, the visible vertices of L_v2p / L_p2m. Stages 1 and 2 skin them once and move them rigidly."""

    def __init__(self, kin: BodyKinematics, loss_vertices: LossVertices, field_: SceneField, config: OptimConfig,
                 data: WindowInput, rng: np.random.Generator):
        self.kin, self.lv, self.field, self.cfg, self.data, self.rng = kin, loss_vertices, field_, config, data, rng
        k, n = data.trans.shape[0], data.fixed
        self.k = k
        self.free_trans = data.trans[n:].clone().requires_grad_()
        self.free_delta = torch.zeros(k - n, 3, dtype=data.trans.dtype, device=data.trans.device, requires_grad=True)
        self.free_body = data.body_pose[n:].clone().requires_grad_()
        lv = loss_vertices
        self.feet = torch.cat([lv.index[lv.left_foot], lv.index[lv.right_foot]])
        self.n_left = lv.left_foot.numel()
        # L_pen's regions as one vertex set, the pairs as positions in it
        pen = torch.unique(torch.cat([torch.cat([a, b]) for a, b in lv.region_pairs]))
        self.pen_pairs = [tuple(torch.searchsorted(pen, r) for r in pair) for pair in self._distinct(lv.region_pairs)]
        self.pen_skin, self.pen_normals = kin.skin_matrix(lv.index[pen]), kin.normal_matrix(lv.index[pen])
        self.visible = None
        self.points_tree = None  # the human points' k-d tree, the same all window
        self.scene_frames = None  # (k,) frames that take L_cont and L_coll, set from the initial motion
        self.imu_pen = None  # the L_pen vertices and normals in the suit's pose (penetration_beyond_imu)

    @staticmethod
    def _distinct(pairs):
        """The pairs with each region tensor mapped once, so a pair and its reverse still share tensors."""
        mapped = {}
        return [tuple(mapped.setdefault(id(r), r) for r in pair) for pair in pairs]

    # -- the current motion -------------------------------------------------------------------------------------
    def trans(self) -> torch.Tensor:
        return torch.cat([self.data.trans[: self.data.fixed], self.free_trans])

    def rotation(self) -> torch.Tensor:
        delta = torch.cat([self.free_delta.new_zeros(self.data.fixed, 3), self.free_delta])
        return root_rotation(delta, self.data.rotation)

    def body_pose(self) -> torch.Tensor:
        return torch.cat([self.data.body_pose[: self.data.fixed], self.free_body])

    def _world_mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """All vertices and normals, world, of the current motion (no gradient)."""
        everything = torch.arange(self.kin.v_shaped.shape[0], device=self.data.trans.device)
        skin, normal = self.kin.skin_matrix(everything), self.kin.normal_matrix(everything)
        with torch.no_grad():
            rot, trans, body = self.rotation(), self.trans(), self.body_pose()
            vs, ns = [], []
            for s in range(0, self.k, SKIN_CHUNK):
                sl = slice(s, s + SKIN_CHUNK)
                world = self.kin.world_transforms(self.kin.local_pose(body[sl]), rot[sl], trans[sl])
                vs.append(skin_world(world, skin).cpu().numpy())
                ns.append(torch.nn.functional.normalize(skin_world(world, normal), dim=-1).cpu().numpy())
        return np.concatenate(vs), np.concatenate(ns)

    # -- what is chosen at the start of a stage ------------------------------------------------------------------
    def _start_stage(self) -> None:
        d, cfg, lv, k = self.data, self.cfg, self.lv, self.k
        self.visible = None
        if d.points is not None:
            verts, normals = self._world_mesh()
            if d.viewer_beams_deg is not None:
                per_frame = visible_from_the_sensor(verts, d.viewer_T, d.viewer_beams_deg, cfg.lidar_columns,
                                                    d.points_mask.any(1).cpu().numpy())
            else:
                per_frame = visible_at_lidar_resolution(verts, normals, d.viewer_T, cfg.lidar_columns,
                                                        cfg.lidar_rows, cfg.lidar_vfov_deg)
            if d.points_scene_margin_m is not None:
                per_frame = self._away_from_the_scene(per_frame, verts, d.points_scene_margin_m)
            idx, mask = pack(per_frame, cfg.max_points_per_frame, self.rng, width=None)
            self.visible = torch.as_tensor(idx, device=d.trans.device)
            self.visible_mask = torch.as_tensor(mask, device=d.trans.device)
        with torch.no_grad():
            local = self.kin.local_pose(self.body_pose())
            world = self.kin.world_transforms(local, self.rotation(), self.trans())
            feet = skin_world(world, self.kin.skin_matrix(self.feet))
            self.stable = self_terms.stable_feet(feet[:, : self.n_left], feet[:, self.n_left:], cfg.stable_foot_move_m)
            # L_coll only where a vertex can reach the scene within the stage: the others add exactly 0
            collision = lv.index[lv.collision]
            s0 = self.field.signed_distance(skin_world(world, self.kin.skin_matrix(collision)))
            if self.scene_frames is None:
                # a frame whose initial body lies largely behind the scene's surface takes no scene terms: the scene
                # there holds the body's own volume (a person mapped where it stood), not something it touches
                self.scene_frames = (s0 < 0).double().mean(1) <= cfg.scene_max_inside
            near = (s0 < cfg.collision_margin_m) & self.scene_frames[:, None]
            columns = torch.nonzero(near.any(0)).squeeze(1)
            frame, column = torch.nonzero(near[:, columns], as_tuple=True)
            # the contact set: both feet, then the collision vertices near the scene in some frame
            self.contact_skin = self.kin.skin_matrix(torch.cat([self.feet, collision[columns]]))
            dev = d.trans.device
            # L_cont reads a foot only in the frames where it is stable (the others add exactly 0): look up those
            self.stable_frames = [torch.nonzero(self.stable[:, side] & self.scene_frames).squeeze(1)
                                  for side in (0, 1)]
            parts = [torch.arange(self.n_left, device=dev), torch.arange(self.n_left, self.feet.numel(), device=dev)]
            foot_frames = [f[:, None].expand(-1, len(v)).reshape(-1) for f, v in zip(self.stable_frames, parts)]
            foot_columns = [v.repeat(len(f)) for f, v in zip(self.stable_frames, parts)]
            self.lookup = (torch.cat(foot_frames + [frame]), torch.cat(foot_columns + [self.feet.numel() + column]))
            self.visible_skin = None if self.visible is None else PerFrameSkin.of(self.kin, self.visible)
            # stages 1 and 2 move these rigidly
            rest = self.kin.world_transforms(local, torch.eye(3, dtype=local.joints.dtype, device=dev)
                                             .expand(k, 3, 3), torch.zeros_like(self.data.trans))
            self.cached = (local, skin_world(rest, self.contact_skin),
                           skin_world(rest, self.visible_skin) if self.visible is not None else None)

    def _away_from_the_scene(self, per_frame: list[np.ndarray], verts: np.ndarray, margin: float) -> list[np.ndarray]:
        """The visible vertices at least `margin` from the scene's surface: the crop of the person's points dropped
        the returns nearer (the static map explains them: a foot on the floor), so such a vertex has no point of its
        own, and L_v2p would pull it to the nearest kept one, higher up the leg, and lift the body."""
        counts = [len(v) for v in per_frame]
        if sum(counts) == 0:
            return per_frame
        frames = np.repeat(np.arange(len(per_frame)), counts)
        at = torch.as_tensor(verts[frames, np.concatenate(per_frame)], device=self.data.trans.device)
        away = (self.field.signed_distance(at) >= margin).cpu().numpy()
        return [v[a] for v, a in zip(per_frame, np.split(away, np.cumsum(counts)[:-1]))]

    def _penetration_allowed(self) -> torch.Tensor | None:
        """Each L_pen pair's depth in the suit's own pose (zero or more), when the config allows it."""
        if not self.cfg.penetration_beyond_imu:
            return None
        if self.imu_pen is None:
            with torch.no_grad():
                d = self.data
                # depths are rigid-invariant: the suit's joint rotations at the identity root
                eye = torch.eye(3, dtype=d.trans.dtype, device=d.trans.device).expand(self.k, 3, 3)
                world = self.kin.world_transforms(self.kin.local_pose(d.imu_body_pose), eye, torch.zeros_like(d.trans))
                self.imu_pen = (skin_world(world, self.pen_skin), skin_world(world, self.pen_normals))
        return torch.relu(self_terms.penetration_depth(*self.imu_pen, self.partners))

    def _assign(self, seen_world: torch.Tensor) -> None:
        d = self.data
        if self.points_tree is None:
            self.points_tree = FrameTree(d.points, d.points_mask)
        idx, self.v2p_mask = self.points_tree.nearest(seen_world, self.visible_mask)
        self.v2p_target = d.points.gather(1, idx[..., None].expand(-1, -1, 3))
        self.p2m_index, self.p2m_mask = nearest_in_frame(d.points, d.points_mask, seen_world, self.visible_mask)

    # -- the loss -----------------------------------------------------------------------------------------------
    def terms(self, stage: int, iteration: int) -> dict[str, torch.Tensor]:
        d, cfg, k = self.data, self.cfg, self.k
        trans, rot = self.trans(), self.rotation()
        pelvis = self.kin.pelvis
        if stage == 3:
            local = self.kin.local_pose(self.body_pose())
            world = self.kin.world_transforms(local, rot, trans)
            contact = skin_world(world, self.contact_skin)
            seen = skin_world(world, self.visible_skin) if self.visible is not None else None
        else:
            local, contact_local, seen_local = self.cached
            contact = place(contact_local, rot, trans, pelvis)
            seen = place(seen_local, rot, trans, pelvis) if seen_local is not None else None
        joints = place(local.joints, rot, trans, pelvis)
        nl, nr = self.n_left, self.feet.numel() - self.n_left
        left, right = contact[:, :nl], contact[:, nl:nl + nr]
        s = self.field.signed_distance(contact[self.lookup])
        # each foot's distances in its stable frames, zero elsewhere (L_cont multiplies those by 0)
        feet_s, at = [], 0
        for frames, n in zip(self.stable_frames, (nl, nr)):
            feet_s.append(s.new_zeros(k, n).index_copy(0, frames, s[at:at + len(frames) * n].view(-1, n)))
            at += len(frames) * n
        out = {
            "trans": smooth.translation_smoothness(trans),
            "sld": self_terms.foot_sliding(left, right, self.stable),
            "cont": scene.foot_contact(feet_s[0], feet_s[1], self.stable),
            "coll": scene.scene_collision(s[at:], frames=k, tolerance=cfg.collision_tolerance_m),
        }
        if stage >= 2:
            out["rot"] = smooth.rotation_smoothness(rot)
            out["jts"] = smooth.joint_smoothness(joints)
        if stage == 3:
            body = self.body_pose()
            out["pose"] = smooth.pose_smoothness(body)
            out["prior"] = self_terms.pose_prior(body, d.imu_body_pose, iteration)
            pen = skin_world(world, self.pen_skin)
            if (iteration - 1) % cfg.penetration_reassign_every == 0:
                self.partners = self_terms.penetration_partners(pen, self.pen_pairs)
                self.pen_allowed = self._penetration_allowed()
            out["pen"] = self_terms.self_penetration(pen, skin_world(world, self.pen_normals), self.partners,
                                                     self.pen_allowed)
        if d.lidar_position is not None:
            head_rot = rot @ local.rotations[:, HEAD]
            out["l2h"] = physical.lidar_head(d.lidar_position, head_rot, joints[:, HEAD], d.lidar_to_head)
        if seen is not None:
            if (iteration - 1) % cfg.reassign_every == 0:
                self._assign(seen)
            out["v2p"] = physical.vertices_to_points(seen, self.v2p_mask, self.v2p_target)
            if stage >= cfg.p2m_from_stage:
                nearest = seen.gather(1, self.p2m_index[..., None].expand(-1, -1, 3))
                out["p2m"] = physical.points_to_mesh(d.points, self.p2m_mask, nearest, cfg.p2m_threshold)
        return {name: cfg.weight(name) * value for name, value in out.items()}

    def run(self) -> WindowResult:
        losses = []
        optimizer = None
        for stage, iterations in enumerate(self.cfg.iterations, start=1):
            new = [[self.free_trans], [self.free_delta], [self.free_body]][stage - 1]
            # one Adam for the whole window, each stage adding its variables: a fresh one would restart the moment
            # estimates of those already optimized, and its first step moves every variable by the learning rate
            # along the sign of its gradient, however small (a frame nothing pulls: its round-off)
            if optimizer is None:
                optimizer = torch.optim.Adam(new, lr=self.cfg.learning_rate)
            else:
                optimizer.add_param_group({"params": new})
            self._start_stage()
            last = {}
            for it in range(1, iterations + 1):
                optimizer.zero_grad(set_to_none=True)
                terms = self.terms(stage, it)
                total = sum(terms.values())
                total.backward()
                optimizer.step()
                last = {name: v.item() for name, v in terms.items()}
            losses.append(last)
        with torch.no_grad():
            return WindowResult(self.trans().cpu().numpy(), self.rotation().cpu().numpy(),
                                self.body_pose().cpu().numpy(), losses)

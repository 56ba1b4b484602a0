"""`BodyModel`: the SMPL layer as a torch module, for either the official files or the open model."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from hisc4d.body.lbs import BodyOutput, face_incidence, lbs
from hisc4d.body.model_file import JOINT_NAMES, ModelFile, find_model_file, read_model_file
from hisc4d.body.regions import BodyRegions, body_regions


class BodyModel(torch.nn.Module):
    """pose (B, 24, 3) or (B, 72) axis-angle, betas (B, S) or (S,), trans (B, 3) -> BodyOutput."""

    def __init__(self, model: ModelFile, num_betas: int = 10, dtype: torch.dtype = torch.float32,
                 device: str | torch.device | None = None):
        super().__init__()
        if num_betas > model.shapedirs.shape[2]:
            raise ValueError(f"{model.path}: has {model.shapedirs.shape[2]} shape components, {num_betas} asked")
        self.model = model
        self.num_betas = num_betas
        self.parents = list(model.parents)
        self.joint_names = JOINT_NAMES

        def buf(name, array, kind=dtype):
            self.register_buffer(name, torch.as_tensor(np.ascontiguousarray(array), dtype=kind, device=device))

        shapedirs = model.shapedirs[..., :num_betas]
        buf("v_template", model.v_template)
        buf("shapedirs", shapedirs.reshape(-1, num_betas).T)  # (S, V*3)
        buf("j_template", model.j_regressor @ model.v_template)
        buf("j_shapedirs", np.einsum("jv,vcs->sjc", model.j_regressor, shapedirs).reshape(num_betas, -1))
        buf("weights", model.weights)
        buf("faces", model.faces, torch.long)
        if model.posedirs is not None:
            # (V, 3, 207) -> (207, V*3), the layout the forward pass multiplies by
            buf("posedirs", model.posedirs.reshape(-1, 207).T)
        else:
            self.posedirs = None
        self.regions: BodyRegions = body_regions(model)
        self._incidence: dict = {}  # per device and dtype, built on first use

    @classmethod
    def load(cls, model: str | Path | None = None, gender: str = "neutral", **kwargs) -> "BodyModel":
        """The file given, else $HISC4D_BODY_MODEL, else the open model that ships with hisc4d."""
        return cls(read_model_file(find_model_file(model, gender)), **kwargs)

    @property
    def dtype(self) -> torch.dtype:
        return self.v_template.dtype

    @property
    def num_vertices(self) -> int:
        return self.v_template.shape[0]

    def forward(self, pose: torch.Tensor, betas: torch.Tensor | None = None,
                trans: torch.Tensor | None = None) -> BodyOutput:
        pose = pose.reshape(pose.shape[0], 24, 3).to(self.dtype)
        b = pose.shape[0]
        if betas is None:
            betas = pose.new_zeros(b, self.num_betas)
        betas = betas.to(self.dtype)
        if betas.ndim == 1:
            betas = betas.expand(b, -1)
        if betas.shape[1] < self.num_betas:
            betas = torch.nn.functional.pad(betas, (0, self.num_betas - betas.shape[1]))
        elif betas.shape[1] > self.num_betas:
            raise ValueError(f"{betas.shape[1]} shape coefficients given, the layer was made for {self.num_betas}")
        if trans is None:
            trans = pose.new_zeros(b, 3)
        return lbs(pose, betas, trans.to(self.dtype), self.v_template, self.shapedirs, self.posedirs,
                   self.j_template, self.j_shapedirs, self.weights, self.parents, self.faces, self.incidence())

    def incidence(self) -> torch.Tensor:
        key = (self.faces.device, self.dtype)
        if key not in self._incidence:
            self._incidence[key] = face_incidence(self.faces, self.num_vertices, self.dtype)
        return self._incidence[key]

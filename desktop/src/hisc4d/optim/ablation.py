"""The paper's ablation of loss groups (its Table 5): the three-stage optimization again with only some groups of
terms, from the same Baseline 2, scene and settings as "ours". Each run is kept in OUT/ablation (its results in
OUT/ablation/persons/ROLE/NAME.npz, its windows in OUT/ablation/optim-NAME, so a rerun resumes);
`hisc4d eval OUT --ablation` prints the table."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hisc4d.optim.config import LOSS_NAMES, OptimConfig

ABLATION_DIR = "ablation"
# The paper's groups (Sec. 3.3): smoothness, self-constraint, scene-aware and physical terms.
LOSS_GROUPS = {"smt": ("trans", "rot", "pose", "jts"), "self": ("sld", "prior", "pen"), "scene": ("cont", "coll"),
               "phy": ("l2h", "v2p", "p2m")}
# Its rows, each a set of groups kept; all four is "ours".
ABLATIONS = (("smt",), ("smt", "self"), ("smt", "self", "phy"), ("smt", "self", "scene"))
assert sorted(sum(LOSS_GROUPS.values(), ())) == sorted(LOSS_NAMES)


def ablation_name(groups: tuple[str, ...]) -> str:
    return "+".join(groups)


def ablated_config(config: OptimConfig, groups: tuple[str, ...]) -> OptimConfig:
    """The settings with every weight outside `groups` set to zero."""
    kept = {name for g in groups for name in LOSS_GROUPS[g]}
    return config.with_changes(weights={n: (w if n in kept else 0.0) for n, w in config.weights.items()})


def run_ablations(out: Path, world_T_lidar: np.ndarray, config: OptimConfig, body, device=None,
                  progress: bool = True) -> list[Path]:
    """Every row of the ablation, one optimization each (the scene's distance field built once)."""
    import torch

    from hisc4d.optim.driver import build_scene_field, default_device, optimize
    from hisc4d.optim.from_output import person_inputs, read_scene, save_ours

    out = Path(out)
    device = torch.device(device) if device is not None else default_device()
    people, initial, spans = person_inputs(out, world_T_lidar)
    scene = read_scene(out)
    field = build_scene_field(scene, people, config, device)
    paths = []
    for groups in ABLATIONS:
        name = ablation_name(groups)
        results = optimize(people, scene, ablated_config(config, groups), out_dir=out / ABLATION_DIR / f"optim-{name}",
                           body=body, device=device, progress=progress, field=field)
        paths += save_ours(out / ABLATION_DIR, initial, spans, results, method=name)
    return paths

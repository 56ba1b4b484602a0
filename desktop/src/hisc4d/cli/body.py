"""`hisc4d body info`: which body model is in use, where it came from, and what it holds."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from hisc4d.body.model_file import ENV_VAR, GENDERS, JOINT_NAMES, find_model_file, read_model_file
from hisc4d.body.regions import PARTS, body_regions


def add_parser(sub) -> None:
    p = sub.add_parser("body", help="the SMPL body model", description="The SMPL body model in use.")
    verbs = p.add_subparsers(dest="body_verb", metavar="ACTION", required=True)
    info = verbs.add_parser(
        "info",
        help="print the model's provenance, vertex count and joints",
        description=f"The model is the file or folder given by --model, else ${ENV_VAR}, else the open model that "
        "ships with hisc4d. Official SMPL .pkl (with or without chumpy) and .npz files are read.",
    )
    info.add_argument("--model", type=Path, help="an SMPL model file, or a folder of them")
    info.add_argument("--gender", choices=GENDERS, default="neutral")
    info.set_defaults(run=run_info)


def _provenance_line(text: str) -> str:
    """The open model keeps its whole recipe as JSON; one line of it is enough here."""
    try:
        doc = json.loads(text)
    except ValueError:
        return text
    versions = ", ".join(f"{k} {v}" for k, v in doc.get("versions", {}).items())
    return f"{doc.get('source', '?')}; built by {doc.get('generator', '?')} ({versions})"


def run_info(args: argparse.Namespace) -> int:
    model = read_model_file(find_model_file(args.model, args.gender))
    regions = body_regions(model)
    v = model.v_template
    joints = model.j_regressor @ v
    print(f"model:       {model.path}")
    print(f"gender:      {model.gender}")
    print(f"provenance:  {_provenance_line(model.provenance)}")
    print(f"licence:     {model.licence}")
    print(f"vertices:    {len(v):,}   faces: {len(model.faces):,}   shape components: {model.shapedirs.shape[2]}"
          f"   pose correctives: {'yes' if model.posedirs is not None else 'none'}")
    print(f"height:      {v[:, 1].max() - v[:, 1].min():.3f} m (rest pose, mean shape)")
    print("joints (rest pose, m):")
    for i, name in enumerate(JOINT_NAMES):
        parent = JOINT_NAMES[model.parents[i]] if model.parents[i] >= 0 else "-"
        x, y, z = joints[i]
        print(f"  {i:2d} {name:15s} parent {parent:15s} ({x:+.3f}, {y:+.3f}, {z:+.3f})")
    print("regions:     " + ", ".join(f"{p} {len(regions.parts[p])}" for p in PARTS))
    print("feet:        " + ", ".join(f"{s} heel {len(regions.heel[s])} toe {len(regions.toe[s])}"
                                      for s in ("left", "right")))
    assert np.all(np.isfinite(v))
    return 0

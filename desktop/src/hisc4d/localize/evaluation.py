"""Evaluation only (reads a simulated capture's truth): `python -m hisc4d.localize.evaluation OUT CAPTURE` prints,
per wearer result in OUT, the paper's GLE (hisc4d.metrics.gle), the truth's own GLE, the end-to-start error against
the truth and the global MPJPE (the truth carried into W as `hisc4d eval` does). The simulated walks do not end
where they start, so the paper's GLE measures the walk as much as the error; the end-to-start error
|(F_end - F_start) - (F_end - F_start)_true| is what GLE measures on a capture that returns to its start."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from hisc4d.body.layer import BodyModel
from hisc4d.metrics.evaluate import _Sim
from hisc4d.metrics.motion import gle
from hisc4d.metrics.results import person_results
from hisc4d.metrics.truth import mpjpe

CHUNK = 200


def wearer_errors(out: Path, capture: Path) -> dict:
    truth = _Sim(capture)
    calib = json.loads((out / "calib.json").read_text())
    w_from_sim = np.array(calib["world_T_lidar0"]) @ np.linalg.inv(truth.gt["frame_world_T_lidar"][0])
    rot, shift = w_from_sim[:3, :3], w_from_sim[:3, 3]
    body = BodyModel.load(dtype=torch.float64)
    reg = body.regions
    feet = np.concatenate([reg.heel["left"], reg.toe["left"], reg.heel["right"], reg.toe["right"]])
    report = {}
    for r in person_results(out):
        if r.role != "wearer":
            continue
        keep = np.flatnonzero(r.valid)
        est, true, err = [], [], 0.0
        with torch.no_grad():
            for s in range(0, len(keep), CHUNK):
                i = keep[s:s + CHUNK]
                o = body(torch.as_tensor(r.poses[i]), torch.as_tensor(r.betas), torch.as_tensor(r.trans[i]))
                gp, gtr, gb = truth.smpl_at("wearer", r.lidar_time_s[i])
                g = body(torch.as_tensor(gp), torch.as_tensor(gb), torch.as_tensor(gtr))
                est.append(o.vertices.numpy()[:, feet])
                true.append(g.vertices.numpy()[:, feet] @ rot.T + shift)
                err += mpjpe(o.joints.numpy(), g.joints.numpy() @ rot.T + shift) * len(i)
        est, true = np.concatenate(est), np.concatenate(true)
        d, dt = est[-1].mean(0) - est[0].mean(0), true[-1].mean(0) - true[0].mean(0)
        report[r.method] = {"frames": int(len(keep)), "gle_m": gle(est, np.arange(len(feet))),
                            "true_gle_m": gle(true, np.arange(len(feet))),
                            "end_to_start_error_m": float(np.linalg.norm(d - dt)), "mpjpe_m": err / len(keep)}
    return report


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("output", type=Path)
    p.add_argument("capture", type=Path)
    args = p.parse_args()
    for method, m in wearer_errors(args.output, args.capture).items():
        print(f"{args.output.name} {method}: GLE {m['gle_m'] * 1e3:.1f} mm (the truth's own "
              f"{m['true_gle_m'] * 1e3:.1f}), end-to-start error {m['end_to_start_error_m'] * 1e3:.1f} mm, "
              f"MPJPE {m['mpjpe_m'] * 1e3:.1f} mm ({m['frames']} frames)")


if __name__ == "__main__":
    main()

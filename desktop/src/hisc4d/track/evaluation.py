"""Evaluation only (reads a simulated capture's truth): `python -m hisc4d.track.evaluation OUT CAPTURE [--plot PNG]`
prints where the tracker's second person is against the true one, per frame, in W (the truth carried into W as
`hisc4d eval` does): how many accepted boxes lie on the true second person and how many on the wearer, the error
of the tracked position (OUT/track.npz) and of each result's pelvis (OUT/persons/second/*.npz); the plot shows the
top view and the errors over time with the second person's true visible pixels."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from hisc4d.body.layer import BodyModel
from hisc4d.errors import file_error
from hisc4d.localize.imu_pose import rest_joints
from hisc4d.metrics.evaluate import _Sim
from hisc4d.metrics.results import person_results

ON_PERSON_M = 0.6  # an accepted box centre this near a true pelvis (horizontally), and nearer it than the other's,
                   # is on that person


def true_pelvis(truth: _Sim, out: Path, role: str, times: np.ndarray) -> np.ndarray:
    """(F, 3) the true pelvis joint of `role` at the LiDAR times, in W."""
    calib = json.loads((out / "calib.json").read_text())
    w_from_sim = np.array(calib["world_T_lidar0"]) @ np.linalg.inv(truth.gt["frame_world_T_lidar"][0])
    _, trans, betas = truth.smpl_at(role, times)
    return (trans + rest_joints(BodyModel.load(), betas)[0]) @ w_from_sim[:3, :3].T + w_from_sim[:3, 3]


def _stats(err: np.ndarray) -> dict:
    return {"median_m": float(np.median(err)), "p90_m": float(np.percentile(err, 90)), "max_m": float(err.max())}


def tracking_errors(out: Path, capture: Path) -> dict:
    out, truth = Path(out), _Sim(Path(capture))
    if not (out / "track.npz").is_file():
        raise file_error(out / "track.npz", "no tracking result (run the tracking stage of hisc4d refine)")
    tr = np.load(out / "track.npz")
    times = np.load(out / "second_at_lidar.npz")["lidar_time_s"]
    second, wearer = (true_pelvis(truth, out, r, times) for r in ("second", "wearer"))
    acc = tr["accepted"].astype(bool)
    d_second, d_wearer = (np.linalg.norm(tr["box_xy"][acc] - p[acc, :2], axis=1) for p in (second, wearer))
    tf = truth.gt["frame_column_times_s"][:, -1] + truth.t0
    frame = np.abs(tf[None, :] - times[:, None]).argmin(1)
    report = {"frames": int(len(times)), "accepted": int(acc.sum()),
              "accepted_on_second": int(((d_second < ON_PERSON_M) & (d_second <= d_wearer)).sum()),
              "accepted_on_wearer": int(((d_wearer < ON_PERSON_M) & (d_wearer < d_second)).sum()),
              "second_visible_frames": int((truth.gt["second_visible_counts"][frame] >= 30).sum()),
              "tracked_xy": _stats(np.linalg.norm(tr["position_xy"] - second[:, :2], axis=1)),
              "_series": {"t": times - times[0], "second": second, "wearer": wearer, "accepted": acc,
                          "box_xy": tr["box_xy"], "position_xy": tr["position_xy"],
                          "visible": truth.gt["second_visible_counts"][frame]}}
    body = BodyModel.load()
    for r in person_results(out):
        if r.role == "second":
            err = np.linalg.norm(r.trans + rest_joints(body, r.betas)[0] - second, axis=1)
            report[f"{r.method}_pelvis"] = _stats(err[r.valid])
            report["_series"][r.method] = err
    return report


def plot(report: dict, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = report["_series"]
    fig, (top, err) = plt.subplots(1, 2, figsize=(14, 6), gridspec_kw={"width_ratios": [1, 2]})
    top.plot(*s["second"][:, :2].T, "g-", lw=2, label="true second pelvis")
    top.plot(*s["wearer"][:, :2].T, "b-", lw=1, label="true wearer pelvis")
    top.plot(*s["position_xy"].T, "r-", lw=1, label="tracked position")
    top.scatter(*s["box_xy"][s["accepted"]].T, s=6, c="r", marker="x", label="accepted boxes")
    top.set_aspect("equal")
    top.set_title("top view in W (m)")
    top.legend(fontsize=7)
    err.semilogy(s["t"], np.linalg.norm(s["position_xy"] - s["second"][:, :2], axis=1), "r-", label="tracked (xy)")
    for method, colour in (("baseline1", "m"), ("baseline2", "k"), ("ours", "c")):
        if method in s:
            err.semilogy(s["t"], s[method], colour + "-", lw=0.8, label=f"{method} pelvis")
    err.set_xlabel("s")
    err.set_ylabel("error against the truth (m)")
    err.legend(fontsize=7, loc="upper left")
    vis = err.twinx()
    vis.plot(s["t"], s["visible"], "g-", lw=0.5)
    vis.set_ylabel("the second person's true visible pixels", color="g")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("output", type=Path)
    p.add_argument("capture", type=Path)
    p.add_argument("--plot", type=Path, help="write the figure here (PNG)")
    args = p.parse_args()
    report = tracking_errors(args.output, args.capture)
    if args.plot:
        plot(report, args.plot)
    report.pop("_series")
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()

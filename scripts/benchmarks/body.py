"""SMPL forward on a batch of frames, CPU: this project's layer against smplx (run in the same process).

The model is a synthetic file in the official layout (6,890 vertices, 207 pose correctives): the official one is
licensed, and the timing depends only on the sizes. The open model (no pose correctives) is timed too.
"""

from __future__ import annotations

import argparse
import pickle
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from hisc4d.body.layer import BodyModel
from hisc4d.body.synthetic import synthetic_smpl



def best_time(fn, repeat: int) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--batch", type=int, default=500)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--threads", type=int, default=torch.get_num_threads())
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    import smplx

    with tempfile.TemporaryDirectory() as tmp:
        data = synthetic_smpl(seed=0, n_vertices=6890)
        np.savez(Path(tmp) / "SMPL_NEUTRAL.npz", **data)
        with open(Path(tmp) / "SMPL_NEUTRAL.pkl", "wb") as fh:
            pickle.dump(data, fh)
        ours = BodyModel.load(Path(tmp) / "SMPL_NEUTRAL.npz")
        ref = smplx.SMPL(model_path=str(Path(tmp) / "SMPL_NEUTRAL.pkl"), batch_size=args.batch)
    g = torch.Generator().manual_seed(0)
    pose = torch.randn(args.batch, 72, generator=g) * 0.4
    betas = torch.randn(args.batch, 10, generator=g)
    trans = torch.randn(args.batch, 3, generator=g)
    with torch.no_grad():
        t_ours = best_time(lambda: ours(pose, betas, trans), args.repeat)
        t_ref = best_time(lambda: ref(betas=betas, global_orient=pose[:, :3], body_pose=pose[:, 3:], transl=trans),
                          args.repeat)
        open_model = BodyModel.load()
        t_open = best_time(lambda: open_model(pose, betas, trans), args.repeat)
        t_normals = best_time(lambda: open_model(pose, betas, trans).vertex_normals, args.repeat)
    print(f"SMPL forward, batch {args.batch}, float32, {args.threads} CPU threads (best of {args.repeat}):")
    print(f"  hisc4d BodyModel (official layout):               {t_ours * 1e3:8.1f} ms")
    print(f"  smplx SMPL (same file, no normals):               {t_ref * 1e3:8.1f} ms")
    print(f"  ratio smplx / hisc4d:                             {t_ref / t_ours:8.2f}")
    print(f"  hisc4d BodyModel, open model ({open_model.num_vertices} vertices):   {t_open * 1e3:8.1f} ms")
    print(f"  the same with vertex normals:                     {t_normals * 1e3:8.1f} ms")


if __name__ == "__main__":
    main()

"""Simulated captures made once and reused: tests and benchmarks across the project ask for the same few captures,
and a capture is remade only when the code or configuration that makes it changes."""
from __future__ import annotations

import fcntl
import hashlib
import os
import shutil
from pathlib import Path

from hisc4d.paths import COMMON_DIR

PACKAGE = Path(__file__).resolve().parents[1]
# What a capture's bytes depend on; any change here makes a new capture.
SOURCES = ("sim", "io", "mocap", "body")
CONFIG = ("config", "lcmtypes")


def cache_root() -> Path:
    """$HISC_SIM_CACHE, else $XDG_CACHE_HOME/hisc4d/sim (~/.cache/hisc4d/sim)."""
    if os.environ.get("HISC_SIM_CACHE"):
        return Path(os.environ["HISC_SIM_CACHE"])
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "hisc4d" / "sim"


def code_fingerprint() -> str:
    """SHA-256 over the simulator's sources, the decoders it writes for, the body model and the shared config."""
    digest = hashlib.sha256()
    files = [p for d in SOURCES for p in (PACKAGE / d).rglob("*") if p.suffix in (".py", ".npz", ".json")]
    files += [p for d in CONFIG for p in (COMMON_DIR / d).rglob("*") if p.is_file()]
    for path in sorted(files):
        digest.update(str(path.relative_to(path.parents[1])).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def simulated_capture(scene: str, duration_s: float, seed: int, root: Path | None = None) -> Path:
    """The folder of `hisc4d sim --scene SCENE --duration DURATION_S --seed SEED`, simulated on first use.

    Concurrent callers wait on a lock instead of simulating twice; a half-written capture is never returned.
    Older captures of the same arguments (made by other code) are removed."""
    from hisc4d.sim.capture import simulate_capture

    root = root or cache_root()
    root.mkdir(parents=True, exist_ok=True)
    name = f"{scene}-{duration_s:g}s-seed{seed}"
    out = root / f"{name}-{code_fingerprint()}"
    with open(root / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if (out / "complete").is_file():
            return out
        for stale in root.glob(f"{name}-*"):
            if stale.is_dir():
                shutil.rmtree(stale)
        partial = root / f".{out.name}.partial"
        shutil.rmtree(partial, ignore_errors=True)
        simulate_capture(scene, duration_s, seed, partial, progress=False)
        (partial / "complete").write_text("")
        partial.rename(out)
    return out


def shared_test_capture() -> Path:
    """The 20 s gym capture (seed 0) every test of the project shares: $HISC4D_SIM_CAPTURE when set, else cached."""
    given = os.environ.get("HISC4D_SIM_CAPTURE")
    return Path(given) if given else simulated_capture("gym", 20.0, 0)

"""Where the project's shared files live, found from this package rather than from the working directory."""

from __future__ import annotations

import os
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
REPO_ROOT = PACKAGE_DIR.parents[2]
COMMON_DIR = REPO_ROOT / "common"


def shared_data_dir() -> Path:
    """The real recordings (`shared/data`): $HISC_SHARED_DATA, else `../shared/data` beside the checkout."""
    env = os.environ.get("HISC_SHARED_DATA")
    return Path(env) if env else REPO_ROOT.parent / "shared" / "data"

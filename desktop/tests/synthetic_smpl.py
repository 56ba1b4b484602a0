"""An official-layout SMPL pickle with chumpy objects in it, written without chumpy (for the loader tests)."""

from __future__ import annotations

import pickle
import sys
import types

from hisc4d.body.synthetic import synthetic_smpl  # noqa: F401  (re-exported for the tests)


def write_pkl_with_chumpy(data: dict, path) -> None:
    """A pickle whose arrays are chumpy objects and whose J_regressor is a scipy sparse matrix, as the official
    files are, written without chumpy installed (a stand-in module named chumpy.ch)."""
    import scipy.sparse

    module = types.ModuleType("chumpy.ch")

    class Ch:
        def __init__(self, x):
            self.x = x

        def __getstate__(self):
            return {"x": self.x, "_cache": {}}

    Ch.__module__ = "chumpy.ch"
    Ch.__qualname__ = "Ch"
    module.Ch = Ch
    saved = {k: sys.modules.get(k) for k in ("chumpy", "chumpy.ch")}
    sys.modules["chumpy"] = types.ModuleType("chumpy")
    sys.modules["chumpy.ch"] = module
    try:
        out = dict(data)
        out["shapedirs"] = Ch(data["shapedirs"])
        out["v_template"] = Ch(data["v_template"])
        out["J_regressor"] = scipy.sparse.csc_matrix(data["J_regressor"])
        with open(path, "wb") as fh:
            pickle.dump(out, fh, protocol=2)
    finally:
        for k, v in saved.items():
            if v is None:
                sys.modules.pop(k, None)
            else:
                sys.modules[k] = v

"""The paper's evaluation metrics (Sec. 5.2) and the ground-truth errors of the simulated captures: one function
each, its definition in its docstring."""

from hisc4d.metrics.motion import acc, cd_foot, fse, gle, stable_feet  # noqa: F401
from hisc4d.metrics.scene import cd_v2p, l_coll, map_to_scene_distance, mesh_distance, visible_vertices  # noqa: F401
from hisc4d.metrics.truth import align_rigid, ate, mpjpe, per_vertex_error, sync_error  # noqa: F401

"""What the compile helper (raytrace/compile_share.py) compiles for patch scenes: its plans,
(dispatcher, argument types, entry) triples with the argument types the kernels are called
with, and what the render compiles meanwhile."""

from __future__ import annotations

import numpy as np
from numba import typeof, types

from . import patch_cells, patch_eval
from .records import Patches, new_cell_scratch, new_patch_scratch


def patch_plan(spec: dict) -> list:
    """The patch walk's search of one sub-patch (``patch_cells.hit_subpatch``, about half of
    the patch kernels' compile time), with the argument types ``patch_walk._walk_chunk``
    calls it with. The parent meanwhile compiles the scene's build kernels, the walk's other
    callees and the shading kernels."""
    pgeo = typeof(patch_record_type_sample(spec.get("trims", True)))
    scratch = typeof(new_patch_scratch.py_func())
    cells = typeof(new_cell_scratch.py_func())
    f8 = types.float64
    args = (pgeo, types.int64, f8, f8, f8, f8, f8, f8, f8, f8, f8, f8, types.boolean, scratch,
            cells, scratch.types[scratch.fields.index("point")])
    return [(patch_cells.hit_subpatch, args, False)]


def patch_record_type_sample(trims: bool):
    """A :class:`records.Patches` of empty arrays, of the dtypes and dimensions
    ``records.patch_record`` gives (tests/test_compile_share.py checks them against a
    scene's)."""
    f8, i8 = np.float64, np.int64
    shapes = {"sub_cp": (f8, 2), "sub_deg": (i8, 2), "sub_dom": (f8, 2), "piece_domain": (f8, 2),
              "seg_cp": (f8, 2), "seg_sense": (f8, 1), "edge_cp": (f8, 2), "edge_box": (f8, 2),
              "edge_band": (f8, 1), "box_frame": (f8, 2), "sub_wide": (f8, 2), "grid": (f8, 1)}
    arrays = [np.zeros((0,) * shapes.get(name, (i8, 1))[1], dtype=shapes.get(name, (i8, 1))[0])
              for name in Patches._fields[:-1]]
    return Patches(*arrays, np.zeros(1, dtype=i8) if trims else None)


def patch_ahead(pgeo) -> list:
    """What this process compiles first while a patch helper runs (``compile_share.ahead``): the hit
    details (normals, curvature), which it would otherwise compile after the walk, where the
    helper's part is done; before the walk, they fill the time it would wait for it."""
    i8, f8, f8_2 = types.int64[::1], types.float64[::1], types.float64[:, ::1]
    return [(patch_eval.hit_details, (i8, i8, f8, f8, typeof(pgeo), f8_2, f8_2, i8, f8_2), True)]

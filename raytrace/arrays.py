"""SceneArrays: the flat arrays a scene becomes, the only thing the render code reads.

Kept apart from scene/build.py so that the render loop and kernels never import the parser or
the algebra (data flows one way: parse -> build -> arrays -> kernels -> image).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class SceneArrays:
    """Everything a render kernel needs, as contiguous arrays (see README: data flow)."""

    width: int
    height: int
    samples: int
    camera: np.ndarray  # float64[18]: origin, forward, right, up, tan_half, aspect, proj, ...
    background: np.ndarray  # float64[3]
    # traced polynomials (irreducible factors), terms in rows poly_start[p]:poly_start[p+1]
    poly_start: np.ndarray
    exps: np.ndarray
    coefs: np.ndarray
    poly_degree: np.ndarray
    poly_mult: np.ndarray
    poly_surface: np.ndarray
    # surfaces: their factors are polys surf_poly_start[s]:surf_poly_start[s+1]
    surf_poly_start: np.ndarray
    surf_clip_kind: np.ndarray
    surf_clip: np.ndarray
    surf_sign: np.ndarray
    surf_material: np.ndarray
    poly_color: np.ndarray  # front and back colour of each traced factor
    light_kind: np.ndarray
    light_data: np.ndarray  # vec (3), rgb * intensity (3), shadows (1)
    scale: float
    shadow_offset: float
    factorizations: list = field(default_factory=list)  # algebra.Factorization per surface

    @property
    def max_degree(self) -> int:
        return int(self.poly_degree.max()) if self.poly_degree.size else 0

"""Write a raytrace scene as a POV-Ray 3.7 scene (for side-by-side benchmarks only).

raytrace is right-handed with z up; POV-Ray is left-handed with y up. Swapping y and z maps
one onto the other without a mirror image, so a point (x, y, z) is written <x, z, y> and a
monomial x^i y^j z^k becomes POV-Ray's xyz(i, k, j).
"""

from __future__ import annotations

import math

from raytrace.scene.model import Scene


def _v(p) -> str:
    return f"<{float(p[0])!r}, {float(p[2])!r}, {float(p[1])!r}>"


def scene_to_pov(scene: Scene, width: int, height: int) -> str:
    cam = scene.camera
    vfov = math.radians(cam.fov)
    hfov = math.degrees(2 * math.atan(math.tan(vfov / 2) * width / height))
    out = ["#version 3.7;", "global_settings { assumed_gamma 1.0 max_trace_level 5 }",
           "background {{ color rgb <{}, {}, {}> }}".format(*scene.image.background),
           f"camera {{ perspective location {_v(cam.position)} look_at {_v(cam.look_at)} "
           f"sky {_v(cam.up)} up y right x*{width}/{height} angle {hfov!r} }}"]
    ambient = 0.0
    for light in scene.lights:
        rgb = "<{}, {}, {}>".format(*(c * light.intensity for c in light.color))
        if light.kind == "point":
            shadow = "" if light.shadows else " shadowless"
            out.append(f"light_source {{ {_v(light.position)} color rgb {rgb}{shadow} }}")
        elif light.kind == "directional":
            far = [-1e6 * d for d in light.direction]
            out.append(f"light_source {{ {_v(far)} color rgb {rgb} parallel "
                       f"point_at <0, 0, 0> }}")
        else:
            ambient += light.intensity
    out.append(f"global_settings {{ ambient_light rgb <{ambient}, {ambient}, {ambient}> }}")
    for surface in scene.surfaces:
        m = surface.material
        color = "<{}, {}, {}>".format(*m.color)
        finish = (f"finish {{ ambient 1 diffuse {m.diffuse} specular {m.specular} "
                  f"roughness {1 / max(m.shininess, 1)} }}")
        if not hasattr(surface, "polynomial"):  # patches: POV-Ray's bicubic_patch (type 1:
            # a fixed tessellation of 2^4 x 2^4 quads, 512 flat triangles per patch)
            patches = []
            for piece in surface.pieces:
                cp = piece.cp[..., :3] / piece.cp[..., 3:]
                if cp.shape[:2] != (4, 4):
                    raise ValueError("POV-Ray's bicubic_patch takes 4 x 4 nets only")
                pts = ", ".join(_v(cp[i, j]) for i in range(4) for j in range(4))
                patches.append(f"bicubic_patch {{ type 1 flatness 0 u_steps 4 v_steps 4 "
                               f"{pts} }}")
            out.append("union {\n  " + "\n  ".join(patches) + f"\n  pigment {{ color rgb "
                       f"{color} }}\n  {finish} }}")
            continue
        poly = surface.polynomial
        terms = ", ".join(f"xyz({i}, {k}, {j}): {float(c.p) / float(c.q)!r}"
                          for (i, j, k), c in zip(poly.monoms(), poly.coeffs()))
        clip = ""
        if surface.clip.kind == "box":
            clip = f"box {{ {_v(surface.clip.lo)}, {_v(surface.clip.hi)} }}"
        elif surface.clip.kind == "sphere":
            clip = f"sphere {{ {_v(surface.clip.lo)}, {surface.clip.radius!r} }}"
        clipping = f"clipped_by {{ {clip} }} bounded_by {{ clipped_by }}" if clip else ""
        out.append(
            f"polynomial {{ {poly.total_degree()}, {terms}\n  sturm {clipping}\n"
            f"  pigment {{ color rgb {color} }}\n  {finish} }}")
    return "\n".join(out) + "\n"

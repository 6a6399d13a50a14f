"""Writes the CAD files the scenes in scenes/ read (needs the [cad] extra):

    python scenes/cad/generate.py

bottle.step, sleeve.step, loft.step: parts built in code with OpenCASCADE (raytrace/cad/
samples.py: the tutorial bottle shelled and filleted, a revolved flanged sleeve with a cross
hole, a loft through three B-spline sections), written as STEP AP214; primitives.3dm: a sphere,
a capped cylinder and a box written with rhino3dm, coloured per object. The files are small
and committed; this script is how they were made (STEP headers carry the date, so a re-run
changes those bytes and nothing else that matters)."""

from __future__ import annotations

import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(os.path.dirname(HERE)))

from raytrace.cad import samples, step  # noqa: E402


def main() -> None:
    for name, build in (("bottle", samples.bottle), ("sleeve", samples.revolved_with_hole),
                        ("loft", samples.loft)):
        path = os.path.join(HERE, f"{name}.step")
        step.write_step(build(), path)
        print(f"wrote {os.path.relpath(path)} ({os.path.getsize(path) // 1024} KiB)")
    path = os.path.join(HERE, "filleted_box.igs")
    step.write_iges(samples.filleted_box(), path)
    print(f"wrote {os.path.relpath(path)} ({os.path.getsize(path) // 1024} KiB)")
    path = os.path.join(HERE, "primitives.3dm")
    samples.write_rhino_primitives(path)
    print(f"wrote {os.path.relpath(path)} ({os.path.getsize(path) // 1024} KiB)")


if __name__ == "__main__":
    main()

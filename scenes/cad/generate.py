"""Writes the CAD files the scenes in scenes/ read (needs the [cad] extra):

    python scenes/cad/generate.py /tmp/cad       # fresh copies in /tmp/cad
    python scenes/cad/generate.py scenes/cad     # replaces the committed files

bottle.step, sleeve.step, loft.step: parts built in code with OpenCASCADE (raytrace/cad/
samples.py: the tutorial bottle shelled and filleted, a revolved flanged sleeve with a cross
hole, a loft through three B-spline sections), written as STEP AP214; primitives.3dm: a sphere,
a capped cylinder and a box written with rhino3dm, coloured per object. The files are small
and committed; this script is how they were made. The output folder is a required argument
because a re-run never reproduces the committed bytes: STEP and IGES headers carry the date,
OpenCASCADE numbers the bottle's entities in a different order from run to run and rhino3dm
stores a creation time, so writing into scenes/cad by default would leave a newcomer's checkout
modified. The geometry is the same every time."""

from __future__ import annotations

import argparse
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(os.path.dirname(HERE)))

from raytrace.cad import samples, step  # noqa: E402


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description="Write the sample STEP, IGES and 3dm files (needs the [cad] extra).",
        epilog="example: python scenes/cad/generate.py /tmp/cad")
    parser.add_argument("out_dir", help="folder to write into (made if missing); "
                        "give scenes/cad to replace the committed files")
    out = parser.parse_args(argv).out_dir
    os.makedirs(out, exist_ok=True)
    for name, build in (("bottle", samples.bottle), ("sleeve", samples.revolved_with_hole),
                        ("loft", samples.loft)):
        path = os.path.join(out, f"{name}.step")
        step.write_step(build(), path)
        print(f"wrote {os.path.relpath(path)} ({os.path.getsize(path) // 1024} KiB)")
    path = os.path.join(out, "filleted_box.igs")
    step.write_iges(samples.filleted_box(), path)
    print(f"wrote {os.path.relpath(path)} ({os.path.getsize(path) // 1024} KiB)")
    path = os.path.join(out, "primitives.3dm")
    samples.write_rhino_primitives(path)
    print(f"wrote {os.path.relpath(path)} ({os.path.getsize(path) // 1024} KiB)")


if __name__ == "__main__":
    main()

"""CAD parts: raytrace on the exact B-rep beside POV-Ray 3.7 and embreex on OpenCASCADE's
tessellation of the same part, then load / build / render time against the face count.

    python benchmarks/bench_cad.py [--width 640 --height 480 --repeat 3]

(a) the shelled, filleted bottle of OpenCASCADE's tutorial (raytrace/cad/samples.py, 68
    faces), written to STEP and rendered by ``raytrace render bottle.step``'s default camera
    and lights, 1 sample per pixel, median render time after compilation;
(b) POV-Ray 3.7 on BRepMesh's tessellation of the same part as a ``mesh2`` with OCC's vertex
    normals (what a user converting the part for POV-Ray would write), deflection 1e-3 of the
    part's size (the triangle count is printed), +WT2, no antialiasing, same camera and
    lights (benchmarks/povray.py);
(c) embreex alone on that tessellation: the same camera rays, closest hit only;
then grids of bottles (1 to ~10,000 faces) in one STEP file: read + convert (wall and this
process's CPU seconds: on a shared machine the CPU figure is the one that compares), build
(hull boxes, Embree), and render seconds. Prints Markdown.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import os
import platform
import shutil
import statistics
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.dirname(HERE))


def tessellation(shape, deflection: float):
    """BRepMesh of every face: (vertices, vertex normals, triangles) with outward normals."""
    from OCP.BRep import BRep_Tool
    from OCP.BRepLib import BRepLib_ToolTriangulatedShape
    from OCP.BRepMesh import BRepMesh_IncrementalMesh
    from OCP.TopAbs import TopAbs_REVERSED
    from OCP.TopLoc import TopLoc_Location

    from raytrace.cad.faces import shape_faces
    BRepMesh_IncrementalMesh(shape, deflection, False, 0.2, True)
    verts, normals, tris, base = [], [], [], 0
    for face in shape_faces(shape):
        loc = TopLoc_Location()
        tri = BRep_Tool.Triangulation_s(face, loc)
        BRepLib_ToolTriangulatedShape.ComputeNormals_s(face, tri)
        trsf = loc.Transformation()
        flip = face.Orientation() == TopAbs_REVERSED
        for i in range(1, tri.NbNodes() + 1):
            p = tri.Node(i).Transformed(trsf)
            n = tri.Normal(i).Transformed(trsf)
            verts.append((p.X(), p.Y(), p.Z()))
            normals.append((n.X(), n.Y(), n.Z()))
        for i in range(1, tri.NbTriangles() + 1):
            t = tri.Triangle(i)
            idx = [base + t.Value(j) - 1 for j in (1, 2, 3)]
            tris.append(idx[::-1] if flip else idx)
        base += tri.NbNodes()
    return np.array(verts), np.array(normals), np.array(tris, dtype=np.int32)


def mesh2(verts, normals, tris, material) -> str:
    """The tessellation as a POV-Ray mesh2 (raytrace's z-up axes swapped to POV's y-up)."""
    def vec(a):
        return ",\n".join(f"<{x:.9g},{z:.9g},{y:.9g}>" for x, y, z in a)
    faces = ",\n".join(f"<{a},{b},{c}>" for a, b, c in tris)
    color = "<{}, {}, {}>".format(*material.color)
    return (f"mesh2 {{\n vertex_vectors {{ {len(verts)},\n{vec(verts)} }}\n"
            f" normal_vectors {{ {len(normals)},\n{vec(normals)} }}\n"
            f" face_indices {{ {len(tris)},\n{faces} }}\n"
            f" pigment {{ color rgb {color} }}\n"
            f" finish {{ ambient 1 diffuse {material.diffuse} specular {material.specular} "
            f"roughness {1 / max(material.shininess, 1)} }} }}\n")


def embree_alone(verts, tris, arrays, width, height, repeat):
    from embreex import mesh_construction, rtcore_scene

    from raytrace.tracer import kernels
    emb = rtcore_scene.EmbreeScene()
    mesh_construction.TriangleMesh(emb, verts.astype(np.float32), tris)
    o = np.empty((width * height, 3))
    d = np.empty((width * height, 3))
    kernels.camera_rays(arrays.camera, width, height, 1, 0, height, o, d)
    o32, d32 = o.astype(np.float32), d.astype(np.float32)
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        emb.run(o32, d32, output=1)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def grid_of(shape, count: int, spacing: float):
    """``count`` copies of ``shape`` on a square grid, in one compound."""
    from OCP.BRep import BRep_Builder
    from OCP.BRepBuilderAPI import BRepBuilderAPI_Transform
    from OCP.gp import gp_Trsf, gp_Vec
    from OCP.TopoDS import TopoDS_Compound

    side = int(np.ceil(np.sqrt(count)))
    compound, builder = TopoDS_Compound(), BRep_Builder()
    builder.MakeCompound(compound)
    for k in range(count):
        trsf = gp_Trsf()
        trsf.SetTranslation(gp_Vec(spacing * (k % side), spacing * (k // side), 0.0))
        builder.Add(compound, BRepBuilderAPI_Transform(shape, trsf, True).Shape())
    return compound


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--no-povray", action="store_true")
    parser.add_argument("--counts", type=int, nargs="+", default=[1, 16, 64, 148])
    args = parser.parse_args()
    os.environ.setdefault("NUMBA_CACHE_DIR", tempfile.mkdtemp(prefix="raytrace-bench-"))

    from bench_algebraic import povray_trace_seconds
    from povray import scene_to_pov

    import raytrace
    from raytrace.cad import samples, step
    from raytrace.tracer.pipeline import render_arrays

    w, h = args.width, args.height
    tmp = tempfile.mkdtemp(prefix="raytrace-bench-cad-")
    bottle = samples.bottle()
    path = os.path.join(tmp, "bottle.step")
    step.write_step(bottle, path)
    print(f"{datetime.date.today()}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores, Python {platform.python_version()}; 1 sample per pixel, "
          f"medians of {args.repeat}")
    print()
    scene = raytrace.load_scene(path)
    arrays = raytrace.prepare(scene, w, h, 1)
    first = render_arrays(arrays)
    ours = [render_arrays(arrays).render_seconds for _ in range(args.repeat)]
    lo, hi = step.bounds(bottle)
    size = float(np.max(np.subtract(hi, lo)))
    verts, normals, tris = tessellation(step.read_shape(path, "step"), 1e-3 * size)
    pov = []
    if shutil.which("povray") and not args.no_povray:
        header = scene_to_pov(dataclasses.replace(scene, surfaces=()), w, h)
        text = header + mesh2(verts, normals, tris, scene.surfaces[0].material)
        pov = [povray_trace_seconds(text, w, h)[0] for _ in range(args.repeat)]
    emb = embree_alone(verts, tris, arrays, w, h, args.repeat)
    o, p = statistics.median(ours), (statistics.median(pov) if pov else None)
    print("| part | size | raytrace render s | POV-Ray mesh2 trace s | POV-Ray / raytrace | "
          "embreex alone s | triangles | first render s |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    print(f"| bottle, {len(scene.surfaces)} faces | {w}x{h} | {o:.3f} | "
          f"{f'{p:.3f}' if p else '-'} | {f'{p / o:.2f}' if p else '-'} | {emb:.4f} | "
          f"{len(tris):,} | {first.compile_seconds + first.render_seconds:.1f} |")
    print()
    print("| bottles | faces | read + convert s | read + convert CPU s | faces / CPU s | build s | "
          "render s |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for count in args.counts:
        grid = os.path.join(tmp, f"grid{count}.step")
        step.write_step(grid_of(bottle, count, 1.6), grid)
        start, cpu = time.perf_counter(), time.process_time()
        sc = raytrace.load_scene(grid)
        load, cpu = time.perf_counter() - start, time.process_time() - cpu
        start = time.perf_counter()
        arr = raytrace.prepare(sc, w, h, 1)
        build = time.perf_counter() - start
        r = render_arrays(arr).render_seconds
        print(f"| {count} | {len(sc.surfaces):,} | {load:.2f} | {cpu:.2f} | "
              f"{len(sc.surfaces) / cpu:.0f} | {build:.2f} | {r:.3f} |")


if __name__ == "__main__":
    main()

"""The kernels read named records: each field holds the array its name says, no kernel indexes
a record by position, and the records' module is part of the kernel-source hash."""

from __future__ import annotations

import os
import re

import raytrace
from conftest import ROOT, SCENES
from raytrace import jit
from raytrace.tracer import kernels, records

# field of the record -> attribute of SceneArrays, written out here (not derived from the code
# under test), so that a swap of two same-typed fields in the record's constructor fails
SCENE_FIELDS = {
    "polys": {"start": "poly_start", "exps": "exps", "coefs": "coefs", "degree": "poly_degree",
              "mult": "poly_mult", "surface": "poly_surface", "color": "poly_color"},
    "surfaces": {"poly_start": "surf_poly_start", "clip_kind": "surf_clip_kind",
                 "clip": "surf_clip", "sign": "surf_sign", "material": "surf_material",
                 "kind": "surf_kind"},
    "lights": {"kind": "light_kind", "data": "light_data"},
    "regions": {"prog_start": "region_prog_start", "prog": "region_prog",
                "leaf_start": "leaf_start", "leaf_factor": "leaf_factor",
                "leaf_want": "leaf_want"},
    "hierarchy": {"lo": "bvh_lo", "hi": "bvh_hi", "child": "bvh_child", "start": "bvh_start",
                  "count": "bvh_count", "items": "bvh_items", "box_lo": "surf_box_lo",
                  "box_hi": "surf_box_hi", "unbounded": "unbounded"},
}


def test_scene_record_fields_hold_the_arrays_they_name():
    arrays = raytrace.prepare(os.path.join(SCENES, "xor_balls.toml"))  # has a region
    geo = kernels.scene_record(arrays)
    for group, fields in SCENE_FIELDS.items():
        record = getattr(geo, group)
        assert record is not None, group
        for field, attribute in fields.items():
            assert getattr(record, field) is getattr(arrays, attribute), f"{group}.{field}"
    assert (geo.polys.abs_coefs == abs(arrays.coefs)).all()


def test_scene_without_regions_has_none_there():
    geo = kernels.scene_record(raytrace.prepare(os.path.join(SCENES, "figure_1.toml")))
    assert geo.regions is None


def test_patch_record_fields_hold_the_arrays_they_name():
    arrays = raytrace.prepare(os.path.join(SCENES, "trimmed_nurbs.toml"))
    record = records.patch_record(arrays.patches)
    for field in records.Patches._fields[:-1]:
        assert getattr(record, field) is getattr(arrays.patches, field), field
    # the last field says whether the kernels compile the trim code: the loops' start
    # offsets where some surface has a loop (this scene has two holes), None where none has
    assert records.Patches._fields[-1] == "trims"
    assert record.trims is arrays.patches.surf_loop_start
    untrimmed = raytrace.prepare(os.path.join(SCENES, "catmull_clark.toml"))
    assert records.patch_record(untrimmed.patches).trims is None


def test_records_module_is_in_the_kernel_hash():
    assert "tracer/records.py" in jit.kernel_sources()


def test_no_kernel_indexes_a_record_by_position():
    pattern = re.compile(r"\b(geo|pgeo|pg|scratch|cells)\[\d")
    found = []
    folder = os.path.join(ROOT, "raytrace", "tracer")
    for name in sorted(os.listdir(folder)):
        if name.endswith(".py"):
            for number, line in enumerate(open(os.path.join(folder, name)), 1):
                if pattern.search(line):
                    found.append(f"tracer/{name}:{number}: {line.strip()}")
    assert not found, "\n".join(found)

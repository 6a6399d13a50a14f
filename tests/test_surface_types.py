"""The registry of surface types (raytrace/scene/surface_types.py): every type is shown by a scene
with a golden image, has a row in the README's tables of types, and refuses an unknown key with
file, line and the nearest known key."""

from __future__ import annotations

import os
import re
import tomllib

import pytest

from conftest import ROOT
from raytrace.errors import SceneError
from raytrace.scene.parse import parse_scene_text
from raytrace.scene.surface_types import PATCH_KEYS, SURFACE_TYPES

SCENES = os.path.join(ROOT, "scenes")
GOLDEN = os.path.join(ROOT, "golden_images")


def _scenes_by_type() -> dict[str, list[str]]:
    """type -> the scenes in scenes/ that show it (as a [[surface]] or an implicitized patch)."""
    found: dict[str, list[str]] = {}
    for name in sorted(os.listdir(SCENES)):
        if name.endswith(".toml"):
            with open(os.path.join(SCENES, name), "rb") as handle:
                top = tomllib.load(handle)
            for surface in top.get("surface", []):
                kinds = [surface.get("type", "algebraic")]
                if isinstance(surface.get("patch"), dict):
                    kinds.append(surface["patch"].get("type"))
                for kind in kinds:
                    found.setdefault(kind, []).append(name)
    return found


def _readme_types() -> set[str]:
    """The types named in the first cell of a row of the README's tables of types."""
    names = set()
    with open(os.path.join(ROOT, "README.md")) as handle:
        for line in handle:
            if line.startswith("| `"):
                names.update(re.findall(r"`(\w+)`", line.split("|")[1]))
    return names


@pytest.mark.parametrize("name", list(SURFACE_TYPES))
def test_every_type_has_a_scene_with_a_golden(name):
    scenes = _scenes_by_type().get(name, [])
    assert scenes, f"no scene in scenes/ uses type = {name!r}"
    goldens = [s for s in scenes if os.path.exists(os.path.join(GOLDEN, s[:-5] + ".exr"))]
    assert goldens, f"the scenes of {name!r} ({scenes}) have no golden in golden_images/"


@pytest.mark.parametrize("name", list(SURFACE_TYPES))
def test_every_type_has_a_readme_row(name):
    assert name in _readme_types(), f"README.md has no table row for type {name!r}"


@pytest.mark.parametrize("name", list(SURFACE_TYPES))
def test_unknown_key_names_file_line_and_the_nearest_key(name):
    entry = SURFACE_TYPES[name]
    assert entry.keys[0] == "type" and len(set(entry.keys)) == len(entry.keys)
    near = entry.keys[-1]
    wrong = near + "s" if not near.endswith("s") else near[:-1]
    text = f'[[surface]]\ntype = "{name}"\n{wrong} = 1\n'
    with pytest.raises(SceneError) as info:
        parse_scene_text(text, "s.toml")
    assert str(info.value) == (f"s.toml:3: surface[0].{wrong}: unknown key {wrong!r}; did you "
                               f"mean {near!r}? (known keys: {', '.join(entry.keys)})")


@pytest.mark.parametrize("name", [n for n, s in SURFACE_TYPES.items() if s.build])
def test_families_share_the_patch_keys(name):
    entry = SURFACE_TYPES[name]
    assert entry.keys == PATCH_KEYS + entry.family_keys and entry.doc


def test_unknown_type_lists_every_registered_type():
    with pytest.raises(SceneError) as info:
        parse_scene_text('[[surface]]\ntype = "bezir"\n', "s.toml")
    assert str(info.value).endswith(f"(choose one of: {', '.join(SURFACE_TYPES)})")

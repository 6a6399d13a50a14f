"""Scene files: TOML text -> validated dataclasses (parse) -> flat arrays (build)."""

from . import parse as _parse  # noqa: F401  (registers the reader behind Scene.from_toml)

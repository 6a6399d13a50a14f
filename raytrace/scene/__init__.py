"""Scene files: TOML text -> validated dataclasses (parse) -> flat arrays (build)."""

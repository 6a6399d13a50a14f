"""Image output: EXR (the only OpenImageIO user besides compare) and PNG previews."""

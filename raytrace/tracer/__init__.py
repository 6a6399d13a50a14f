"""Camera rays, closest hits, shading and the render loop (named tracer/ so that the package
attribute raytrace.render stays the API function)."""

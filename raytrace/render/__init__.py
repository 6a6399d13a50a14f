"""Camera, tracing, shading and the tiled render loop."""

"""Surface families: one module per family; Numba kernels behind validating functions."""

"""Univariate root solvers (Numba kernels behind validating Python functions)."""

from .sturm import count_real_roots, real_roots

__all__ = ["count_real_roots", "real_roots"]

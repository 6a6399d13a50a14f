"""Plane equations in scene tables: pencils (pairs of planes) and bundles (triples), read as
exact polynomials of degree 1 for the constructions of Sederberg's pencils and bundles."""

from __future__ import annotations

from ..algebra import ExpressionError, parse_polynomial
from .reader import Table, type_name


def parse_pencils(t: Table, key: str, count: int) -> list:
    """``count`` pencils of planes, each a pair of plane equations ["P0", "P1"] meaning the
    planes (1 - t) P0 + t P1; returns exact polynomials [(P0, P1), ...]."""
    raw = t.raw(key)
    if not isinstance(raw, list) or len(raw) != count:
        raise t.error(key, f"must be {count} pencils, each a pair of plane equations such as "
                           f"[\"x\", \"x - 1\"], not {type_name(raw)}")
    out = []
    for i, pair in enumerate(raw):
        if not isinstance(pair, list) or len(pair) != 2:
            raise t.error((key, i), "a pencil is a pair of plane equations [\"P0\", \"P1\"]")
        planes = []
        for j, text in enumerate(pair):
            if not isinstance(text, str):
                raise t.error((key, i, j), f"must be a string, not {type_name(text)}")
            try:
                poly = parse_polynomial(text)
            except ExpressionError as exc:
                raise t.error((key, i, j), str(exc)) from None
            if poly.total_degree() != 1:
                raise t.error((key, i, j), f"must be a plane a x + b y + c z + d (degree 1), "
                                           f"not degree {poly.total_degree()}")
            planes.append(poly)
        out.append(tuple(planes))
    return out


def parse_bundles(t: Table, key: str = "planes") -> list:
    """Three bundles, each three plane equations [P_s, P_t, P_u]."""
    raw = t.raw(key)
    if not isinstance(raw, list) or len(raw) != 3:
        raise t.error(key, "must be three bundles, each three plane equations [Ps, Pt, Pu]")
    out = []
    for i, bundle in enumerate(raw):
        if not isinstance(bundle, list) or len(bundle) != 3:
            raise t.error((key, i), "a bundle is three plane equations [\"Ps\", \"Pt\", \"Pu\"]")
        planes = []
        for j, text in enumerate(bundle):
            sub = Table(t.ctx, {"p": text}, t.path + (key, i, j), ("p",))
            try:
                poly = parse_polynomial(sub.string("p"))
            except ExpressionError as exc:
                raise t.error((key, i, j), str(exc)) from None
            if poly.total_degree() != 1:
                raise t.error((key, i, j), "must be a plane a x + b y + c z + d (degree 1)")
            planes.append(poly)
        out.append(tuple(planes))
    return out

"""Parametric patches: every family is converted exactly to rational tensor-product Bezier
pieces (homogeneous control points), which one Newton/Embree intersector serves.

Modules, one per family: ``bezier`` (the common form and its algebra), ``nurbs`` (B-spline and
NURBS surfaces, Bezier extraction by knot insertion), ``triangular`` (triangular Bezier patches,
as tensor patches with one collapsed edge), ``curves`` (the curves the constructions use),
``constructions`` (plane, bilinear, ruled, tabulated, revolved, Coons, Hermite, Catmull-Rom,
rational expressions), ``trim`` (trim loops in the parameter domain), ``hull`` (refinement into
flat sub-patches and their conservative boxes for Embree).
"""

"""CAD files as exact trimmed NURBS: STEP and IGES through OpenCASCADE (OCP), Rhino .3dm through
rhino3dm. Each B-rep face becomes the same record a ``nurbs`` surface with a ``trim`` becomes
(rational Bezier pieces and trim loops in its (u, v) domain), traced by the one patch tracer.

Both packages are the optional extra ``[cad]``; they are imported only when a CAD file is read.
This package imports ``raytrace.patches`` and never ``raytrace.scene`` (the scene reader,
``scene/parse_cad.py``, turns :class:`CadError` into the usual one-line SceneError)."""

from __future__ import annotations


class CadError(ValueError):
    """A CAD file that cannot be read or converted; the message says why (and which face).
    ``line``: the line of the file the reader stopped at, where it says."""

    def __init__(self, message: str, line: int | None = None) -> None:
        super().__init__(message)
        self.line = line


EXTRA_MESSAGE = ("reading CAD files needs the optional extra: pip install 'raytrace[cad]' "
                 "(cadquery-ocp-novtk and rhino3dm)")

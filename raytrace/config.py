"""Numerical flags and resource limits, in one place.

Every threshold here is *relative* (to a polynomial's coefficient norm, to the scene's size or to
the machine epsilon); none is an absolute distance, so results do not change when a scene is scaled.
"""

from __future__ import annotations

#: Highest total degree of an algebraic surface (POV-Ray stops at 35).
MAX_DEGREE = 40

#: Longest equation text accepted, in characters.
MAX_EQUATION_LENGTH = 200_000

#: Deepest nesting of parentheses / unary operators in an equation.
MAX_NESTING = 200

#: Longest number literal, in characters, and largest decimal exponent in a literal.
MAX_NUMBER_DIGITS = 400
MAX_DECIMAL_EXPONENT = 400

#: Largest scene file (tomllib and the line scanner read about 1 MiB a second).
MAX_SCENE_BYTES = 4 * 1024 * 1024

#: Deepest nesting of arrays and inline tables in a scene file (a patch net needs 3).
MAX_TOML_NESTING = 32

#: Largest coefficient size (bits of numerator or denominator) a constant power may produce.
MAX_COEFFICIENT_BITS = 20_000

#: Memory an image may take before we refuse to allocate it (bytes). Raise with --max-memory.
DEFAULT_MAX_IMAGE_BYTES = 8 * 1024**3

#: Most values (width x height x channels) `raytrace compare` reads from one image (it needs
#: about 32 bytes of buffers per value: 8 GiB).
COMPARE_MAX_VALUES = 2**28

#: Largest samples per pixel.
MAX_SAMPLES = 4096

#: Relative size of leading coefficients that are dropped when a composed polynomial is trimmed
#: (a coefficient this small changes the polynomial on [0, 1] by less than its rounding error).
TRIM_RELATIVE = 1e-14

#: A Sturm remainder whose coefficients are all below this many ulps (times the degree) of
#: the terms that produced it is zero: the sequence ends there (g has a multiple root).
STURM_ZERO_ULPS = 32.0

#: ... and one within this factor of that test is a near miss: the ray may have a multiple or
#: clustered root double precision cannot resolve, so the tracer re-solves it exactly.
STURM_NEAR_FACTOR = 1e4

#: A doubtful piece's root is proved to lie within this fraction of the piece (solvers/
#: certify.py) before the exact re-solve is skipped (a piece lies inside its clip volume, so
#: this is below the 1e-9 of the scene's size the tests demand); the proof gives up after
#: this many sub-intervals.
CERTIFY_WINDOW = 1e-10
CERTIFY_BUDGET = 400

#: Shadow rays leave the surface at this distance, relative to the scene's size.
SHADOW_OFFSET_RELATIVE = 1e-7

#: Default far distance of an unclipped surface, relative to the camera's distance to look_at.
DEFAULT_FAR_RELATIVE = 1e3

#: Default near distance, relative to the camera's distance to look_at.
DEFAULT_NEAR_RELATIVE = 1e-9

#: Rows rendered per progress update.
ROWS_PER_BLOCK = 8

#: Bytes of buffers one pixel needs while rendering and writing (all channels, float32 copies).
IMAGE_BYTES_PER_PIXEL = 176

#: An image whose buffers exceed the memory limit is streamed: its EXR is written band by band
#: as the bands are rendered (io/exr.py BandWriter), each band's buffers at most this size
#: (or the limit, if smaller, shared by the bands in flight); bands are a multiple of 16 rows,
#: the EXR's blocks of zip compression, when that many fit.
STREAM_BAND_BYTES = 256 * 1024**2

#: Most pixels of an image, streamed or not: 65536^2, whose EXR may take up to 56 bytes a pixel
#: (224 GiB) before compression. Beyond it a typo (a million squared) would run for days.
MAX_IMAGE_PIXELS = 2**32

#: A composed ray polynomial whose |coefficients| sum to more than this many times its largest
#: value at s = 0, 1/2, 1 is ill-conditioned for a Sturm sequence: its interval is halved.
SUBDIVIDE_CONDITION = 1e3

#: A composed ray polynomial whose coefficients' rounding-error bound (the composition run on
#: |c|, |o|, |d| times its count of rounding steps: tracer/roots.py) exceeds this many ulps of
#: their norm lost too much to cancellation for a Sturm sequence (dense polynomials with huge
#: coefficients): its interval is halved like an ill-conditioned one, and doubted at the end.
COMPOSE_LOSS_ULPS = 1e6

#: At most this many halvings of one ray interval (2^depth pieces at the very most).
MAX_SUBDIVISION_DEPTH = 12

#: Where the Bernstein filter does not cull a ray piece, it is tried again on the halves,
#: quarters, ... down to 2^-depth of the piece (de Casteljau: solvers/sturm.py,
#: bernstein_split) before a Sturm sequence is built.
BERNSTEIN_SPLIT_DEPTH = 3

#: At most this many algebraic surfaces in one scene (each ray's list of candidate surfaces
#: from the bounding-volume hierarchy lives in a fixed-size scratch array).
MAX_SURFACES = 4096

# -- solid regions (type = "region") ---------------------------------------------------------

#: Room for the roots of all of one region's factors along one ray, for its distinct
#: factors, and for its inequalities (the kernels keep them in fixed-size scratch arrays; the
#: scene builder refuses regions whose total factor degree could overflow them).
MAX_REGION_ROOTS = 256
MAX_REGION_FACTORS = 32
MAX_REGION_LEAVES = 32

# -- parametric patches -----------------------------------------------------------------------

#: Highest degree of a Bezier piece in either direction (NURBS of higher degree are refused).
PATCH_MAX_DEGREE = 20

#: A sub-patch is flat enough for a hull box once every control point lies within this fraction
#: of its diagonal from the bilinear patch through its corners ...
PATCH_FLATNESS = 0.04

#: ... or after this many refinement levels (4^levels sub-patches per piece at the very most).
PATCH_MAX_REFINE = 6

#: Hull boxes are padded by this fraction of the scene's half-size (many float32 steps, so the
#: cast for Embree cannot open a gap between a surface and its box) ...
PATCH_HULL_PAD = 2e-5

#: ... and a ray is re-cast this far (same units) past each hull hit to find the next one; less
#: than the padding, so a ray never skips a box it passes through.
PATCH_RECAST_OFFSET = 4e-6

#: Newton iterations per seed, and how far (in sub-patch widths) an iterate may leave it.
PATCH_NEWTON_ITERATIONS = 24
PATCH_NEWTON_MARGIN = 0.5

#: A Newton solution is accepted when the point is this close to the ray, relative to the
#: scene's size (the "hit points lie on the surface to 1e-9" promise, with room to spare).
PATCH_NEWTON_TOLERANCE = 1e-12

#: The certified cell search in a sub-patch (tracer/patch_cells.py): deepest level of cells,
#: and most cells per sub-patch and ray (a ray that reached it would count as undecided; none
#: has in any scene or test) ...
PATCH_CELL_DEPTH = 96  # splits and interval Newton steps, each at least halving a cell
PATCH_CELL_LIMIT = 400000

#: Each cell is searched widened by this fraction of its width on every side, so a crossing on
#: the border between two cells lies inside one of them (the root cell's widened net is made
#: once per scene, patches/pack.py: widened).
PATCH_CELL_WIDEN = 1.0 / 16.0

#: ... and the band, relative to the scene's size: a cell smaller than this in space that the
#: control net cannot cull and the Krawczyk test cannot decide holds the ray within this
#: distance of the surface (a ray through a pole, or touching a silhouette): its centre is the
#: hit (where that lies outside the sub-patch and is rejected, the cell's point nearest it
#: inside). Far above the rounding of the projected control points (about 1e-14 of the size).
PATCH_BAND = 1e-12

#: A crossing found just outside its Bezier piece is kept when it is within 1e-12 of the
#: piece's parameter range, or within the distance the rounding of the ray's plane conditions
#: can move it (tracer/patch_eval.py: in_piece), but never more than this (of the range,
#: measured in space: the overshoot times how fast the surface moves along that parameter
#: there, relative to its net, so that near a pole or a triangle's collapsed corner, where
#: the angular parameter moves the point by almost nothing, the overshoot in it may be far
#: larger): so that neighbouring pieces overlap to more than rounding and no ray aimed at
#: their shared edge passes between them. (1e-9 was too little: on small pieces far from the origin,
#: e.g. a 0.01-wide fan of triangles 1e3 away, 64 ulp of a coordinate over the sine of a
#: grazing angle move the crossing further, and 0.5-0.8% of rays aimed at the fan's shared
#: edges and vertex passed between two triangles, tests/test_patch_exact.py.) Only rays that
#: rounding cannot tell from ones through the edge are kept this far outside an open boundary.
PATCH_EDGE_CAP = 1e-6

#: At a pole (S_u x S_v = 0, e.g. the teapot's lid) the normal is taken this far (in the
#: sub-patch's parameters) towards its centre: the limit normal, to rounding.
PATCH_POLE_NUDGE = 1e-6

#: Largest estimated work of an interpolated surface's exact solve, in bit operations (about
#: 1 s on one core, as long as FLINT's solve may hold off Ctrl-C; algebra/interpolate.
#: solve_cost), checked before the solve starts.
INTERPOLATE_MAX_WORK = 5e8

#: Largest magnitude of any scene vector (camera, lights, clip volumes, colours): beyond it
#: squared distances overflow and the camera's frame is meaningless.
MAX_COORDINATE = 1e12

#: Largest distance of a patch control point from the origin (a unit patch with one point at
#: 1e10 divides by zero in the curvature sampling; 1e9 still renders).
PATCH_MAX_COORDINATE = 1e8

#: Largest magnitude of a patch parameter range (powers of it up to the degree must fit).
PATCH_MAX_PARAMETER = 1e6

#: Most numbers in one array of a patch surface (control points, vertices, heights, ...).
PATCH_MAX_NUMBERS = 1_000_000

#: Largest estimated work of a B-spline/NURBS net's conversion to Bezier pieces (row copies
#: of Boehm insertion; 7e6 a second; a bicubic 85 x 85 net is about 1e7).
PATCH_MAX_NET_WORK = 1e7

#: Longest trim loop (its crossing check compares every pair of edges: 2048 points take
#: about 0.5 s) and most holes in one surface.
PATCH_MAX_TRIM_POINTS = 2048
PATCH_MAX_TRIM_LOOPS = 64

#: Highest implicit degree `type = "implicitized"` searches (the null space has
#: (d+1)(d+2)(d+3)/6 unknowns; a bicubic patch's degree 18 would be 1330).
IMPLICITIZE_MAX_DEGREE = 6

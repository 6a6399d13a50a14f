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

#: Largest coefficient size (bits of numerator or denominator) a constant power may produce.
MAX_COEFFICIENT_BITS = 20_000

#: Memory an image may take before we refuse to allocate it (bytes). Raise with --max-memory.
DEFAULT_MAX_IMAGE_BYTES = 8 * 1024**3

#: Largest samples per pixel.
MAX_SAMPLES = 4096

#: Relative size of leading coefficients that are dropped when a composed polynomial is trimmed
#: (a coefficient this small changes the polynomial on [0, 1] by less than its rounding error).
TRIM_RELATIVE = 1e-14

#: A Sturm remainder whose coefficients are all below this many ulps (times the degree) of
#: the terms that produced it is zero: the sequence ends there (g has a multiple root).
STURM_ZERO_ULPS = 32.0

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

#: A composed ray polynomial whose |coefficients| sum to more than this many times its largest
#: value at s = 0, 1/2, 1 is ill-conditioned for a Sturm sequence: its interval is halved.
SUBDIVIDE_CONDITION = 1e3

#: At most this many halvings of one ray interval (2^depth pieces at the very most).
MAX_SUBDIVISION_DEPTH = 12

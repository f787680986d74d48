"""Every numeric tolerance of the project, in one place.

Why each value is what it is is said beside it; tests and the comparison import these names
rather than writing literals.
"""

#: Below this length a vector is treated as zero (normals, L, R, e). Far below float64 noise for
#: unit-scale scenes, far above denormals, so 1/len never overflows.
ZERO_LENGTH = 1e-300

#: Squared lengths strictly between these need no pre-scaling before a square root: they
#: neither overflowed nor underflowed (lighting.normalize, rule 5), so 1/√ of them is exact.
PLAIN_SQUARE_LO, PLAIN_SQUARE_HI = 1e-290, 1e290

#: Square length under which an interpolated/corner normal counts as degenerate and falls back
#: to the face normal. Corner normals are stored as float32 in Blender, so anything below
#: (1e-7)² carries no direction.
DEGENERATE_NORMAL_SQ = 1e-14

#: An interpolated per-pixel normal shorter than this has no direction: the renderer's shader
#: (node and OSL backends) falls back to the true normal Ng there, as Cycles does for a zero
#: smooth normal. Far below float32 noise of unit corner normals, far above float32 denormals.
ZERO_NORMAL_LENGTH = 1e-30

#: Distance (BU) under which a light counts as sitting on the shading point: it then contributes
#: ambient only, since L is undefined.
LIGHT_AT_POINT = 1e-12

#: The edge band: where a pixel centre lies within this many pixels of a triangle's edge, a
#: renderer's float32 ray/triangle test may legitimately land on either side of it, so the
#: verdict accepts every triangle (or the background) whose band holds the centre
#: (docs/verdict.md). Cycles samples centres to within 4e-6 px (measured) and EEVEE's
#: rasteriser snaps to 1/256 px, so 0.01 px is a wide margin.
EDGE_PIXELS = 0.01

#: Where float32 cannot place an edge within EDGE_PIXELS (geometry far from the origin), the edge
#: band widens to this many float32 ulps of the largest coordinate involved (camera or vertex):
#: a watertight float32 ray/triangle test places an edge to about one ulp, so 2 covers it with
#: a factor-two margin (the far_from_origin hard case passes with it on Cycles and EEVEE).
FLOAT32_EDGE_ULPS = 2.0

#: A renderer's float32 hit positions are good to a few ulps of the largest coordinate involved;
#: a point light within this many ulps of a surface's tangent plane makes the lit test a tie.
FLOAT32_POSITION_ULPS = 8.0

#: Barycentric coordinates may go this far below zero at a covered pixel centre (rasteriser).
RASTER_EPS = 1e-12

#: Max abs error allowed between a Cycles study render (float32 shading) and the evaluator.
CYCLES_MAX_ABS = 1e-4

#: EEVEE's film accumulates in half float: about 1e-3 relative, so 2e-3 absolute for values ≤ 1.
EEVEE_MAX_ABS = 2e-3

#: Agreement between the evaluator (float64) and an independent high-precision computation.
HIGH_PRECISION_AGREEMENT = 1e-9

#: A student's float image (EXR, PFM) of a handout is judged as a Cycles render is: a float32
#: renderer of the formula is good to about 1e-5 (Cycles, measured), so 1e-4 has a factor ten.
GRADE_FLOAT_MAX_ABS = CYCLES_MAX_ABS

#: The steepest slope of the sRGB encoding (its linear segment near black, 12.92; the power
#: segment's slope at its start is 12.7 and falls from there): the most a linear error grows
#: when encoded.
SRGB_MAX_SLOPE = 12.92


def display_tolerance(levels, encoding):
    """The tolerance of an integer image with ``levels`` steps (255 for 8 bits, 65535 for 16)
    in ``encoding`` ("srgb" or "linear"), in display values in [0, 1]:

        ½ step (rounding to the nearest level) + slope × GRADE_FLOAT_MAX_ABS

    the float tolerance a renderer has before it quantises, carried through the encoding's
    steepest slope (SRGB_MAX_SLOPE for sRGB, 1 for linear). 8-bit sRGB: 0.5/255 + 12.92e-4 =
    3.25e-3 = 0.83 step; 8-bit linear: 0.53 step. A correct 8-bit render is off by at most ½
    step plus its float error, so it passes; a channel off by two steps from the right level
    is at least 1.5 steps from the exact value, beyond 0.83, so it fails (docs/grading.md)."""
    slope = SRGB_MAX_SLOPE if encoding == "srgb" else 1.0
    return 0.5 / levels + slope * GRADE_FLOAT_MAX_ABS

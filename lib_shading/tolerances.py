"""Every tolerance used by lib_shading, named once (spec references in brackets)."""

#: A face whose area is below this times its squared mean edge length is
#: degenerate and has no normal [spec 4].
DEGENERATE_AREA_REL = 1e-12

#: A light (or the viewer) closer to the shaded point than this, in scene
#: units, contributes nothing [spec 2, 3].
MIN_DISTANCE = 1e-9

#: A summed vertex normal shorter than this times the sum of the lengths of
#: its terms counts as zero (opposite faces cancel) and falls back [spec 4].
ZERO_NORMAL_REL = 1e-6

#: A normal (after transform or interpolation) shorter than this is invalid.
MIN_NORMAL_LENGTH = 1e-20

#: Points processed per chunk by the lighting kernel; bounds peak memory to
#: roughly ``CHUNK_POINTS * 40 * 4`` bytes of float32 temporaries.
CHUNK_POINTS = 1 << 18

#: Relative tolerance between two computations of one colour that add the same
#: float32 terms in another order: a different chunk size, thread count or
#: CPU. The lighting kernel forms each colour as a matrix product (one
#: non-negative term per light and lobe, plus ambient), and BLAS picks its
#: kernel, and so its order of summation, by CPU (AVX-512, AVX2 ...) and by
#: the shape of the block. A sum of m non-negative float32 terms in two
#: orders differs by at most 2 (m - 1) u of its value (u = 2**-24); 2e-6
#: covers m = 17 (ambient, then diffuse and specular for 8 lights). The
#: result is therefore equal under chunking and threads to this tolerance,
#: not bit for bit; so is a relight against a shade from scratch (the same
#: stage on the same samples, in blocks that may start elsewhere).
REORDERED_SUM_RTOL = 2e-6

#: A closed, consistently oriented mesh component counts as enclosing a
#: volume with outward normals (the render may skip its hidden back faces)
#: only when its signed volume exceeds this times the sum of the absolute
#: values of its per-triangle terms: far above their float64 rounding.
ENCLOSED_VOLUME_REL = 1e-9

#: Ray-cast visibility against the rasterizer (lib_shading.eye_rays): a
#: sample may see another triangle only where its centre lies within this
#: many samples of a triangle's edge (the rasterizer's snapped fixed point),
#: plus EYE_RAY_EDGE_TIE_REL times the size of its coordinates (measured from
#: the scene's centre) and its distance, in scene units (the ray test's
#: float32, 16 ulp); and where both see the same triangle
#: their colours agree to this (float32 interpolation of the same corners:
#: the rasterizer's planes stepped along runs, the ray's barycentrics;
#: measured up to 2.1e-5 under a specular exponent of 24).
EYE_RAY_EDGE_TIE = 1e-3
EYE_RAY_EDGE_TIE_REL = 2.0 ** -20
EYE_RAY_COLOUR_ATOL = 5e-5

__all__ = [
    "DEGENERATE_AREA_REL",
    "MIN_DISTANCE",
    "ZERO_NORMAL_REL",
    "MIN_NORMAL_LENGTH",
    "CHUNK_POINTS",
    "REORDERED_SUM_RTOL",
    "ENCLOSED_VOLUME_REL",
    "EYE_RAY_EDGE_TIE",
    "EYE_RAY_EDGE_TIE_REL",
    "EYE_RAY_COLOUR_ATOL",
]

#: The render reads a triangle's facing from the sign of its screen area
#: (one pass with the cull), unless that area is within this fraction of the
#: product of its edges' lengths, or within float64 rounding of the
#: coordinates (nearly edge-on): those, and the triangles with a vertex
#: outside the guard band, take the camera-space test, so that the two
#: agree on every triangle.
FACING_AREA_REL = 1e-9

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

#: A relit value against the same shade from scratch. Both run the same
#: lighting stage on the same samples, but the kernel's colour product goes
#: through BLAS in blocks that may start at other samples, and BLAS may round
#: a row differently by its place in a block on another x86 machine: at
#: most this, relative and absolute, for values of order 1.
RELIGHT_TOL = 1e-6

__all__ = [
    "DEGENERATE_AREA_REL",
    "MIN_DISTANCE",
    "ZERO_NORMAL_REL",
    "MIN_NORMAL_LENGTH",
    "CHUNK_POINTS",
    "RELIGHT_TOL",
]

"""The lecture's scanline algorithm, written plainly: the test oracle.

This module is deliberately slow. It loops in pure Python over triangles,
scanlines and pixels, uses no NumPy vectorisation, and follows the lecture
(seed/README.md, sections 3 and 4) formula by formula, so that it can be read
and believed. :mod:`lib_shading.raster` must agree with it.

It is an evaluation tool, not part of the shader: no shader module calls it.
It is a second, independent implementation of the lecture's rasterization
and interpolation, kept only to check the one rasterizer the shader has
(``lib_shading/tests``, ``benchmarks/bench_raster.py``).

Gouraud (intensity interpolation), for a scanline ``y`` crossing the edges
``b-c`` and ``b-a`` of a triangle, and a pixel ``x`` of the span::

    I1 = Ib + (Ic - Ib)(y - yb)/(yc - yb)     (edge b-c, at x1)
    I2 = Ib + (Ia - Ib)(y - yb)/(ya - yb)     (edge b-a, at x2)
    I  = I1 + (I2 - I1)(x - x1)/(x2 - x1)     (along the span)

``I`` may have any number of channels. Phong (normal interpolation) applies
the same formulas to each component of the normal (and of the position), then
renormalises the normal and calls a per-point shading function.

Coordinates and coverage are those of :mod:`lib_shading.raster`: pixel
``(i, j)`` has its centre at ``(i + 0.5, j + 0.5)``, row 0 at the bottom, and
vertices snapped to the grid of ``2**-s`` px (``s`` passed in, normally
``raster.subpixel_bits(...)``). Here the snapped coordinates are Python
integers and every coverage decision is made with exact rational arithmetic
(``fractions.Fraction``), by the scanline form of the top-left rule:

- a scanline ``y`` meets the triangle when ``ymin < y <= ymax``;
- a pixel centre ``x`` on it is covered when ``x_left <= x < x_right``.

The lecture's divisions by zero, and what is done about each:

- ``yc - yb = 0`` or ``ya - yb = 0`` (a horizontal edge): the scanline is
  never interpolated along a horizontal edge. With the vertices sorted by
  ``y`` into lo, mid, hi, the long edge lo-hi has ``yhi > ylo`` (else the
  triangle has no scanline), and for a scanline through ``ymid`` the edge
  chosen is the one that is not horizontal.
- ``x2 - x1 = 0`` (a span one point wide): then ``x_left == x_right`` and the
  half-open span covers no pixel. Should floating point still make the two
  equal for a covered pixel, ``I = I1`` (then ``I1 == I2`` up to rounding).
"""

from __future__ import annotations

import math
from fractions import Fraction


def _snap(value, s):
    """A pixel coordinate as an integer multiple of ``2**-s`` (round half to even)."""
    return round(value * (1 << s))


def _covered_pixels(tri, width, height, s):
    """Yield ``(i, j, xs, ys)`` for every pixel centre covered by ``tri``.

    ``tri``: three ``(x, y)`` vertices in pixel space. ``xs, ys`` are the
    pixel centre in pixel units, as floats.
    """
    X = [_snap(float(v[0]), s) for v in tri]
    Y = [_snap(float(v[1]), s) for v in tri]
    area2 = (X[1] - X[0]) * (Y[2] - Y[0]) - (Y[1] - Y[0]) * (X[2] - X[0])
    if area2 == 0:
        return
    step = 1 << s
    half = 1 << (s - 1)
    lo, mid, hi = sorted(range(3), key=lambda v: Y[v])
    # Only the rows and columns near the triangle are visited; the tests
    # below decide, so these ranges only need to be wide enough.
    for j in range(max(0, Y[lo] // step - 1), min(height, Y[hi] // step + 1)):
        y = j * step + half
        if not (Y[lo] < y <= Y[hi]):
            continue
        # The long edge lo-hi always crosses; the other one is lo-mid below
        # ymid, mid-hi above (and the non-horizontal one at ymid).
        x_long = X[lo] + Fraction((X[hi] - X[lo]) * (y - Y[lo]), Y[hi] - Y[lo])
        if y <= Y[mid] and Y[mid] > Y[lo]:
            x_short = X[lo] + Fraction((X[mid] - X[lo]) * (y - Y[lo]), Y[mid] - Y[lo])
        else:
            x_short = X[mid] + Fraction((X[hi] - X[mid]) * (y - Y[mid]), Y[hi] - Y[mid])
        x_left, x_right = min(x_long, x_short), max(x_long, x_short)
        for i in range(max(0, math.floor(x_left) // step - 1), min(width, math.ceil(x_right) // step + 1)):
            x = i * step + half
            if x_left <= x < x_right:
                yield i, j, (i + 0.5), (j + 0.5)


def _snapped_float(tri, s):
    """The snapped vertices as floats in pixel units (exact)."""
    scale = float(1 << s)
    return [(_snap(float(v[0]), s) / scale, _snap(float(v[1]), s) / scale) for v in tri]


def _lerp(i_from, i_to, t):
    return [a + (b - a) * t for a, b in zip(i_from, i_to)]


def _interpolate(tri, values, x, y):
    """The lecture's edge-then-span interpolation at ``(x, y)``.

    ``tri``: three snapped ``(x, y)`` vertices (floats); ``values``: three
    lists of channels. Returns a list of channels.
    """
    lo, mid, hi = sorted(range(3), key=lambda v: tri[v][1])
    # b: the vertex shared by the two edges the scanline crosses.
    if y <= tri[mid][1] and tri[mid][1] > tri[lo][1]:
        b, a, c = lo, mid, hi      # edges b-c (long) and b-a (short), below ymid
    else:
        b, a, c = hi, mid, lo      # edges b-c (long) and b-a (short), above ymid
    xb, yb = tri[b]
    xa, ya = tri[a]
    xc, yc = tri[c]
    Ib, Ia, Ic = values[b], values[a], values[c]
    # Edge b-c: yc != yb because it is the long edge lo-hi.
    t1 = (y - yb) / (yc - yb)
    I1 = _lerp(Ib, Ic, t1)
    x1 = xb + (xc - xb) * t1
    # Edge b-a: ya != yb by the choice of b above.
    t2 = (y - yb) / (ya - yb)
    I2 = _lerp(Ib, Ia, t2)
    x2 = xb + (xa - xb) * t2
    if x2 == x1:
        return list(I1)
    return _lerp(I1, I2, (x - x1) / (x2 - x1))


def scanline_gouraud(triangles, values, width, height, s):
    """Gouraud: interpolate per-vertex values across each triangle.

    - ``triangles``: a sequence of triangles, each three ``(x, y)`` vertices
      in pixel space.
    - ``values``: per triangle, three sequences of channels (any number).
    - ``s``: the subpixel bits of the snap.

    Returns a list of ``(pixel_index, triangle_index, channels)`` for every
    covered pixel of every triangle, in triangle order (a pixel covered twice
    appears twice). ``pixel_index = j * width + i``.
    """
    out = []
    for t, tri in enumerate(triangles):
        snapped = _snapped_float(tri, s)
        vals = [[float(c) for c in values[t][v]] for v in range(3)]
        for i, j, x, y in _covered_pixels(tri, width, height, s):
            out.append((j * width + i, t, _interpolate(snapped, vals, x, y)))
    return out


def scanline_phong(triangles, normals, width, height, s, shade=None, positions=None):
    """Phong: interpolate normals (and positions) across each triangle, then shade.

    - ``triangles``: triangles in pixel space, as in :func:`scanline_gouraud`.
    - ``normals``: per triangle, three ``(nx, ny, nz)`` vertex normals.
    - ``positions``: optional, per triangle, three ``(px, py, pz)`` vertex
      positions, interpolated the same way.
    - ``shade(position, normal) -> channels``: the per-point model, called with
      the interpolated position (or None) and the renormalised normal (or None
      where it has zero length). Default: return the normal itself.

    Returns a list of ``(pixel_index, triangle_index, channels)`` (channels
    None where ``shade`` returns None, as the default does for a zero normal).
    """
    if shade is None:
        def shade(position, normal):
            return normal
    out = []
    for t, tri in enumerate(triangles):
        snapped = _snapped_float(tri, s)
        nvals = [[float(c) for c in normals[t][v]] for v in range(3)]
        pvals = [[float(c) for c in positions[t][v]] for v in range(3)] if positions is not None else None
        for i, j, x, y in _covered_pixels(tri, width, height, s):
            n = _interpolate(snapped, nvals, x, y)
            length = math.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
            unit = [c / length for c in n] if length > 0.0 else None
            p = _interpolate(snapped, pvals, x, y) if pvals is not None else None
            value = shade(p, unit)
            out.append((j * width + i, t, None if value is None else list(value)))
    return out

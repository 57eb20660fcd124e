"""Exact, vectorised triangle rasterization in pixel space.

The one rasterizer of Shading Lab: the texture target runs it in UV space,
the camera render in screen space (after clipping to a guard band, so that
coordinates stay far below the fixed point's limit).

Coordinates ("pixel space")
---------------------------
Float64 ``(x, y)``. Pixel ``(i, j)`` covers ``[i, i+1) x [j, j+1)``; its
*sample* is its centre ``(i + 0.5, j + 0.5)``. ``y`` points up and row
``j = 0`` is the bottom row, as in Blender's ``Image.pixels``. The flat pixel
index is ``j * width + i``. :func:`uv_to_pixel` maps UV to pixel space
(``x = u * width``, ``y = v * height``), so texel ``i`` has its centre at
``u = (i + 0.5) / width`` as spec 6 says.

Coverage rule
-------------
A sample is covered when it lies inside the triangle, either winding. A sample
exactly on an edge belongs to the triangle only if the edge is a *left* edge
(the interior lies on its +x side) or a *top* edge (a horizontal edge with the
interior below it, -y): the top-left rule, written for y up. So an edge
shared by two triangles gives each of its samples to exactly one of them, and
a vertex shared by a fan gives its sample to exactly one triangle. In
scanline terms: a row ``y`` is in the triangle when ``ymin < y <= ymax`` and a
sample ``x`` of that row when ``x_left <= x < x_right``. Zero-area triangles
cover nothing; triangles with a non-finite coordinate cover nothing.

The test is exact. The vertices are snapped to a fixed-point grid of
``2**-s`` pixel (``s`` = :func:`subpixel_bits`, 16 for every ordinary UV map,
fewer only when some vertex lies very far outside the image) and the edge
functions are evaluated in int64 without any rounding, as GPUs do. Snapping
moves a vertex by at most ``2**-(s+1)`` pixel (8e-6 pixel for ``s = 16``),
and because shared vertices snap to the same point, no gap or double cover
can open along a shared edge.

Barycentrics
------------
The barycentric coordinates ``bc (k, 3)`` are those of the sample in the
snapped triangle, in the triangle's own vertex order, ``bc[:, v]`` being the
weight of vertex ``v``. They lie in [0, 1] (up to float32 rounding) and sum
to 1 for every covered sample; nothing is extrapolated, even for slivers.

Order, overlap and memory
-------------------------
Fragments come in ascending triangle order (within a triangle: by row, then
x, or by column for a triangle scanned by columns), so when results are
written in the order they come, a later triangle wins where triangles
overlap; :meth:`Rasterizer.coverage` resolves that explicitly (in any
processing order) and counts the pixels covered more than once. The texture
bake processes triangles in tiles instead (``order="tiles"``), for memory
locality, and resolves overlaps through the coverage.

Work is cut into chunks of about ``max_samples`` candidate samples
(bounding-box area): small triangles are batched many to a chunk, a large one
is split into blocks of lines. Each chunk is processed as runs, (triangle,
row) pairs or, for a triangle taller than wide, (triangle, column) pairs,
whose exact integer end points are computed for all runs of the chunk at
once; samples are then expanded from runs. So peak memory is
O(triangles) for the set-up plus O(max_samples) per chunk, independent of the
image size, and no Python loop runs per pixel or per triangle.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Iterator, NamedTuple

import numpy as np

#: Candidate samples (bounding-box area) per chunk.
DEFAULT_MAX_SAMPLES = 1 << 16

#: Largest number of subpixel bits used by the fixed-point snap.
MAX_SUBPIXEL_BITS = 16

#: Longest piece of a run in :class:`SampleRows` (its number of rows).
PIECE = 16

#: Snapped coordinates are kept below 2**_L_MAX so that every product in the
#: edge functions fits in int64 (see :func:`subpixel_bits`).
_L_MAX = 29


def uv_to_pixel(uv, width: int, height: int) -> np.ndarray:
    """UV to pixel space: ``x = u * width``, ``y = v * height``.

    ``uv (..., 2) float`` -> ``(..., 2) float64``. Texel ``(i, j)``, whose
    centre is ``((i + 0.5) / width, (j + 0.5) / height)`` in UV, has its
    centre at ``(i + 0.5, j + 0.5)`` in pixel space; row 0 is the bottom row
    (v = 0), as in Blender's ``Image.pixels``.
    """
    uv = np.asarray(uv, dtype=np.float64)
    if width == height:          # a scalar product: several times faster than a (2,) broadcast
        return uv * float(width)
    return uv * np.array([float(width), float(height)])


class Spans(NamedTuple):
    """One chunk of covered runs of samples.

    A run is a (triangle, row) pair, or for a triangle taller than wide a
    (triangle, column) pair (``vertical``): it covers the samples
    ``(i0 + d, j0)``, or ``(i0, j0 + d)`` if vertical, for ``d < length``.

    - ``tri``    ``(s,) int64``: triangle index (into the input triangles).
    - ``i0``     ``(s,) int64``, ``j0 (s,) int64``: the run's first pixel.
    - ``length`` ``(s,) int64``: number of covered samples, >= 1.
    - ``vertical`` ``bool``: the runs of this chunk go up (+y), else right (+x).
    - ``bc0``    ``(s, 3) float64``: barycentrics of the first sample
      (None unless asked for).
    - ``dbc``    ``(s, 3) float64``: their change per step along the run, so
      sample ``d`` has ``bc0 + d * dbc`` (None unless asked for).
    """

    tri: np.ndarray
    i0: np.ndarray
    j0: np.ndarray
    length: np.ndarray
    vertical: bool = False
    bc0: np.ndarray = None
    dbc: np.ndarray = None

    @property
    def n_samples(self) -> int:
        return int(self.length.sum())

    def first_pixel(self, width: int) -> np.ndarray:
        """``(s,) int64``: flat index of each run's first sample."""
        return self.j0 * width + self.i0

    def stride(self, width: int) -> int:
        """Flat-index step between consecutive samples of a run."""
        return width if self.vertical else 1

    def samples(self, width: int):
        """The runs' samples: ``(rep (k,), off (k,), pixel (k,))`` int64, the
        run of each sample (see :func:`expand`), its offset along the run and
        its flat pixel index ``j * width + i``."""
        rep, off = expand(self.length)
        pixel = np.take(self.first_pixel(width), rep)
        pixel += off * self.stride(width)
        return rep, off, pixel

    def rows(self, width: int, piece: int = PIECE) -> "SampleRows":
        """The runs' samples in rows of equal offset (:class:`SampleRows`)."""
        return SampleRows(self, width, piece)

    def subset(self, sel: np.ndarray) -> "Spans":
        """The runs ``sel`` (an index or mask array) of this chunk."""
        pick = (lambda a: None if a is None else a[sel])
        return Spans(self.tri[sel], self.i0[sel], self.j0[sel], self.length[sel], self.vertical,
                     pick(self.bc0), pick(self.dbc))


class SampleRows:
    """The samples of a :class:`Spans` chunk, laid out the way the lecture's
    scanline walks a span: its first value, then one step per sample.

    Each run is cut into *pieces* of at most ``piece`` samples; the pieces are
    sorted by length, longest first (``p`` of them). Sample ``t`` of every
    piece longer than ``t`` forms row ``t`` (``t < piece``): ``counts[t]``
    samples, the first ``counts[t]`` pieces in that order, stored at
    ``offsets[t] ...``. So a value that is affine along the runs is filled row
    by row, each row the one before it plus the step (:meth:`expand`), in one
    NumPy call per row and without a gather per sample.

    - ``span`` ``(p,) int64``: the run of each piece, ``along (p,) int64``
      the offset of its first sample in that run;
    - ``tri``, ``i0``, ``j0`` ``(p,) int64``: its triangle and first pixel;
    - ``length`` ``(p,) int64``: its number of samples, in ``1 .. piece``;
    - ``counts``, ``offsets``: ``list[int]``, one per row;
    - ``k``: the number of samples; ``pixel`` ``(k,) int64`` their flat pixel
      indices ``j * width + i``;
    - ``vertical``: the runs go up (+y), else right (+x).
    """

    def __init__(self, spans: Spans, width: int, piece: int = PIECE):
        piece = max(int(piece), 1)
        length = spans.length
        if len(length) and int(length.max()) > piece:
            n_pieces = -(-length // piece)
            span = np.repeat(np.arange(len(length)), n_pieces)
            first = np.cumsum(n_pieces) - n_pieces
            base = (np.arange(len(span)) - np.take(first, span)) * piece   # offset of each piece in its run
            plen = np.minimum(np.take(length, span) - base, piece)
        else:
            span, base, plen = None, None, length
        order = np.argsort((piece - plen).astype(np.uint8 if piece < 256 else np.int64), kind="stable")
        self.span = order if span is None else np.take(span, order)
        self.length = np.take(plen, order)
        self.tri = np.take(spans.tri, self.span)
        self.i0 = np.take(spans.i0, self.span)
        self.j0 = np.take(spans.j0, self.span)
        self.along = np.zeros(len(order), dtype=np.int64) if base is None else np.take(base, order)
        if base is not None:                                            # the pieces' first pixels
            if spans.vertical:
                self.j0 += self.along
            else:
                self.i0 += self.along
        self.vertical = spans.vertical
        # counts[t]: pieces longer than t (a prefix, as they are sorted).
        tally = np.bincount(self.length, minlength=piece + 1)[1:]          # pieces of length 1 .. piece
        counts = np.cumsum(tally[::-1])[::-1]
        self.counts = [int(c) for c in counts if c > 0]
        self.offsets = [0] + np.cumsum(self.counts)[:-1].tolist() if self.counts else []
        self.k = int(sum(self.counts))
        self.pixel = np.empty(self.k, dtype=np.int64)
        if self.k:
            stride = spans.stride(width)
            np.multiply(self.j0, width, out=self.pixel[:self.counts[0]])
            self.pixel[:self.counts[0]] += self.i0
            self._fill(self.pixel[None, :], stride)

    def _fill(self, out: np.ndarray, step) -> None:
        """Rows 1.. of ``out (ch, k)`` from row 0 (its first ``counts[0]``
        columns): each row the previous one plus ``step`` (a scalar, or
        ``(ch, p)`` per piece)."""
        scalar = np.ndim(step) == 0
        for t in range(1, len(self.counts)):
            c, o = self.counts[t], self.offsets[t]
            po = self.offsets[t - 1]
            np.add(out[:, po:po + c], step if scalar else step[:, :c], out=out[:, o:o + c])

    def expand(self, start: np.ndarray, step: np.ndarray, out: np.ndarray) -> np.ndarray:
        """``out (ch, k)``: the values ``start + d * step`` at the samples,
        ``d`` the offset along the piece, for ``start``, ``step`` ``(ch, p)``
        given per piece (at its first sample). Returns ``out``."""
        if self.k:
            out[:, :self.counts[0]] = start
            self._fill(out, step)
        return out

    def spread(self, per_piece: np.ndarray) -> np.ndarray:
        """``(k, ...)``: the value of each sample's piece, for ``per_piece (p, ...)``."""
        return np.concatenate([per_piece[:c] for c in self.counts]) if self.k else per_piece[:0]

    def offsets_along(self) -> np.ndarray:
        """``(k,) int64``: each sample's offset along its piece."""
        return np.repeat(np.arange(len(self.counts)), self.counts)


class Fragments(NamedTuple):
    """One chunk of covered samples.

    - ``pixel`` ``(k,) int64``: flat pixel index ``j * width + i``.
    - ``tri``   ``(k,) int64``: triangle index.
    - ``bc``    ``(k, 3) float32``: barycentrics (None unless asked for).
    """

    pixel: np.ndarray
    tri: np.ndarray
    bc: np.ndarray = None


@dataclass
class Coverage:
    """Result of :meth:`Rasterizer.coverage`.

    - ``owner``   ``(height, width) int32``: the triangle that covers each
      pixel (the highest index where several do), -1 where none does.
    - ``overlap`` ``int``: number of pixels covered by more than one triangle.
    - ``samples`` ``int``: number of covered samples, counted with multiplicity.
    """

    owner: np.ndarray
    overlap: int
    samples: int


def subpixel_bits(pixel_tris, width: int, height: int) -> int:
    """The fixed-point precision ``s`` (vertices are snapped to ``2**-s`` px).

    ``s = min(16, 29 - e)`` where ``2**e`` bounds the absolute value of every
    coordinate of the triangles that can touch the image, and the image size.
    Then every snapped value is below ``2**29`` and every product of the edge
    functions below ``2**62``. Raises ``ValueError`` when a coordinate is so
    far out (beyond ``2**28`` px) that ``s`` would fall below 1.
    """
    return _prepare(np.asarray(pixel_tris, dtype=np.float64).reshape(-1, 3, 2), int(width), int(height))[1]


def cull(pixel_tris, width: int, height: int):
    """``(candidates (m,) int64, s)``: the triangles of ``pixel_tris (t, 3,
    2)`` that can cover a sample (finite, their bounding box reaching the
    image and holding a sample centre, widened by more than the snap) and
    the snap precision of all that touch the image (:func:`subpixel_bits`,
    which raises the same ``ValueError``). A :class:`Rasterizer` of candidates only, with
    ``bits=s, culled=True``, skips its own cull.

    The sample test: the snap moves a vertex by at most ``2**-(s + 1)``, so
    a box widened by ``2**-s`` that holds no sample centre ``(i + 0.5, j +
    0.5)`` belongs to a triangle that covers no sample. Triangles smaller
    than the sample spacing that miss every centre (a dense mesh in a small
    image) are so dropped before any per-triangle set-up, when there are
    many triangles for the samples (:data:`SMALL_TRIANGLES`)."""
    return _prepare(np.asarray(pixel_tris, dtype=np.float64).reshape(-1, 3, 2), int(width), int(height),
                    holding=True)


def _prepare(tris: np.ndarray, width: int, height: int, bits: int | None = None, holding: bool = False):
    """Cull triangles that cannot touch the image; choose the snap precision
    (``bits``, when given, is taken as it is: the bound pass is skipped).
    ``holding``: also drop those whose box holds no sample centre
    (:func:`cull`'s sample test; the rasterizer's exact test on the snapped
    triangles needs none), when there are many triangles for the samples
    (:data:`SMALL_TRIANGLES`).

    Returns ``(candidates (m,) int64, s)``.
    """
    x = [np.ascontiguousarray(tris[:, v, 0]) for v in range(3)]
    y = [np.ascontiguousarray(tris[:, v, 1]) for v in range(3)]
    return cull_columns(x, y, width, height, bits, None if holding else False)


def cull_columns(x, y, width: int, height: int, bits: int | None = None, holding: bool | None = True):
    """:func:`cull` of the triangles whose vertex ``v`` is at ``(x[v],
    y[v])`` (three ``(t,) float64`` arrays each, pixel space): ``(candidates
    (m,) int64, s)``, the sample test applied if ``holding`` (None: when the
    candidates are many for the samples, :data:`SMALL_TRIANGLES`). Every value is
    per triangle, except ``s``, which the largest coordinate sets: so the
    candidates of a mesh taken in chunks are the chunks' candidates, and its
    ``s`` the smallest of theirs (the render's whole-mesh pass)."""
    with np.errstate(invalid="ignore"):
        finite = np.isfinite(x[0]) & np.isfinite(x[1]) & np.isfinite(x[2])
        finite &= np.isfinite(y[0]) & np.isfinite(y[1]) & np.isfinite(y[2])
        box = [np.minimum(np.minimum(x[0], x[1]), x[2]), np.maximum(np.maximum(x[0], x[1]), x[2]),
               np.minimum(np.minimum(y[0], y[1]), y[2]), np.maximum(np.maximum(y[0], y[1]), y[2])]
        # Conservative: exact culling happens on the snapped coordinates.
        near = finite & (box[1] >= 0.0) & (box[0] <= width) & (box[3] >= 0.0) & (box[2] <= height)
    candidates = np.flatnonzero(near).astype(np.int64)
    if bits is None:
        bound = float(max(width, height, 1))
        if len(candidates):
            if len(candidates) == len(near):
                big = [box[1], box[3], -box[0], -box[2]]
            else:
                big = [np.take(b, candidates) for b in (box[1], box[3])] \
                    + [-np.take(b, candidates) for b in (box[0], box[2])]
            bound = max(bound, max(float(b.max()) for b in big))
        e = math.frexp(bound)[1]  # bound < 2**e
        bits = min(MAX_SUBPIXEL_BITS, _L_MAX - e)
        if bits < 1:
            raise ValueError(
                f"triangle coordinates reach {bound:.3g} px, too far outside the "
                f"{width}x{height} image to rasterize exactly"
            )
    bits = int(bits)
    if holding is None:
        holding = len(candidates) * SMALL_TRIANGLES > width * height
    if holding:
        candidates = _holding_a_sample(candidates, box, bits, x, y)
    return candidates, bits


#: The sample test of :func:`cull` runs when there are more triangles
#: than the samples over this (so that many may be smaller than a sample);
#: with fewer, nearly every triangle holds a sample and the test is skipped.
SMALL_TRIANGLES = 4


def _holding_a_sample(candidates: np.ndarray, box, s: int, x=None, y=None) -> np.ndarray:
    """The ``candidates`` whose bounding box (``box``: x min, x max, y min,
    y max, ``(t,)`` arrays over all triangles), widened by ``2**-s``, holds
    a sample centre in x and in y. With the vertices ``x``, ``y`` (three
    ``(t,)`` arrays each), a box that holds one centre only keeps its
    triangle only if that centre is within the snap of the triangle
    (:func:`_near_the_centre`): a sub-sample triangle of a dense mesh often
    holds a centre in its box but not in itself."""
    if not len(candidates):
        return candidates
    widen = 2.0 ** -s
    whole = len(candidates) == len(box[0])
    holds, first, single = None, [], None
    for lo, hi in ((box[0], box[1]), (box[2], box[3])):
        lo = (lo if whole else np.take(lo, candidates)) - (0.5 + widen)
        hi = (hi if whole else np.take(hi, candidates)) - (0.5 - widen)
        # A whole number (sample index) in [lo, hi].
        i0, i1 = np.ceil(lo), np.floor(hi)
        ok = i0 <= i1
        holds = ok if holds is None else holds & ok
        first.append(i0)
        single = (i0 == i1) if single is None else single & (i0 == i1)
    if x is not None:
        one = np.flatnonzero(holds & single)
        if len(one):
            at = one if whole else np.take(candidates, one)
            cx, cy = np.take(first[0], one) + 0.5, np.take(first[1], one) + 0.5
            holds[one] = _near_the_centre([np.take(c, at) for c in x], [np.take(c, at) for c in y], cx, cy, widen)
    return candidates if holds.all() else candidates[holds]


def _near_the_centre(x, y, cx: np.ndarray, cy: np.ndarray, widen: float) -> np.ndarray:
    """``(n,) bool``: False only where the point ``(cx, cy)`` lies outside
    the triangle ``(x[v], y[v])`` (three ``(n,)`` arrays each) by more than
    the snap can move an edge (a vertex moves by at most ``widen / 2`` in x
    and in y, so by less than ``widen``), with room for float64 rounding;
    True (kept) where the triangle is so thin that the snap may turn it over."""
    with np.errstate(invalid="ignore", over="ignore"):
        area2 = (x[1] - x[0]) * (y[2] - y[0]) - (y[1] - y[0]) * (x[2] - x[0])
        sign = np.sign(area2)
        perimeter = 0.0
        outside = np.zeros(len(cx), bool)
        for k in range(3):
            ex, ey = x[(k + 1) % 3] - x[k], y[(k + 1) % 3] - y[k]
            length = np.abs(ex) + np.abs(ey)                  # >= the Euclidean length
            perimeter = perimeter + length
            edge = ex * (cy - y[k]) - ey * (cx - x[k])         # > 0 on the inside of a positive triangle
            outside |= edge * sign < -(2.0 * widen * length + CENTRE_ROUNDING)
        steady = np.abs(area2) > 4.0 * widen * perimeter + CENTRE_ROUNDING
    return ~(outside & steady)


#: Absolute room, in squared samples, for the float64 rounding of the edge
#: functions of :func:`_near_the_centre` (coordinates up to a few frame sizes:
#: rounding near 1e-12).
CENTRE_ROUNDING = 1e-9


class Rasterizer:
    """Triangles in pixel space, set up once, rasterized on demand.

    ``pixel_tris (t, 3, 2) float`` are the vertex coordinates in pixel space
    (see the module docstring); ``width``, ``height`` the image size.

    The set-up keeps O(t) arrays for the ``m`` triangles that can cover a
    sample, in processing order:

    - ``tri_index (m,) int64``: their indices into ``pixel_tris``;
    - ``j0, j1`` / ``i0, i1`` / ``c0, c1`` ``(m,) int64``: the rows, columns
      and (for column runs) columns they can cover, clipped to the image;
    - ``vertical (m,) bool``: scanned by columns (fewer lines than rows);
    - the edge functions at the samples, ``E_k(i, j) = D_k i + G_k j + K_k``
      (int64, exact; ``k`` opposite vertex ``k``, positive inside, the
      top-left tie-break folded into ``K_k``), as the bound slots of the runs
      (those of row runs and of column runs each built on first use), and
      the barycentric planes (float64).
    """

    def __init__(self, pixel_tris, width: int, height: int, order: str = "index", bits: int | None = None,
                 culled: bool = False):
        """``bits``: the snap precision to use instead of the one these
        triangles need (:func:`subpixel_bits`), which must be at most that
        (it is used as it is, unchecked): a part
        of a larger set of triangles rasterized with the set's precision
        covers exactly what the whole set would. ``culled`` (with ``bits``):
        every triangle is a candidate of :func:`cull` (finite, reaching the
        image), so the cull is skipped. ``order``: ``"index"`` (default) processes the triangles in
        ascending index order, so chunks and :meth:`fragments` come in that
        order; ``"tiles"`` processes them in 32 x 32 pixel tiles, row by row
        (by the corner of their bounding box), which keeps the writes of a
        chunk close together in memory. Coverage, and which triangle wins
        where they overlap, do not depend on the order."""
        if order not in ("index", "tiles"):
            raise ValueError(f"order must be 'index' or 'tiles', got {order!r}")
        self.order = order
        width, height = int(width), int(height)
        if width < 1 or height < 1:
            raise ValueError(f"image size must be at least 1x1, got {width}x{height}")
        self.width, self.height = width, height
        tris = np.asarray(pixel_tris, dtype=np.float64).reshape(-1, 3, 2)
        self.n_triangles = len(tris)
        if culled and bits is not None:
            cand, s = np.arange(len(tris), dtype=np.int64), int(bits)
        else:
            cand, s = _prepare(tris, width, height, bits)
        self.subpixel_bits = s
        step = 1 << s
        half = 1 << (s - 1)
        self._step, self._half = step, half

        # Column-wise (one contiguous (m,) array per vertex) throughout: NumPy
        # is much faster on those than on (m, 3) arrays.
        scale = float(step)
        cand_tris = tris if len(cand) == len(tris) else np.take(tris, cand, axis=0)
        X = [np.rint(cand_tris[:, v, 0] * scale).astype(np.int64) for v in range(3)]   # snapped x
        Y = [np.rint(cand_tris[:, v, 1] * scale).astype(np.int64) for v in range(3)]   # snapped y
        area2 = (X[1] - X[0]) * (Y[2] - Y[0]) - (Y[1] - Y[0]) * (X[2] - X[0])

        # Sample rows j with Ys = step*j + half in (Ymin, Ymax], columns whose
        # Xs lies in [Xmin, Xmax]; clipped to the image.
        xmin, xmax = np.minimum(np.minimum(X[0], X[1]), X[2]), np.maximum(np.maximum(X[0], X[1]), X[2])
        ymin, ymax = np.minimum(np.minimum(Y[0], Y[1]), Y[2]), np.maximum(np.maximum(Y[0], Y[1]), Y[2])
        j0 = np.maximum((ymin - half) // step + 1, 0)
        j1 = np.minimum((ymax - half) // step, height - 1)
        i0 = np.maximum(-((half - xmin) // step), 0)
        i1 = np.minimum((xmax - half) // step, width - 1)
        keep = (area2 != 0) & (j0 <= j1) & (i0 <= i1)
        keep = np.flatnonzero(keep)
        if order == "tiles":
            tiles_x = ((width - 1) >> 5) + 1
            tile = (np.take(j0, keep) >> 5) * tiles_x + (np.take(i0, keep) >> 5)
            if (((height - 1) >> 5) + 1) * tiles_x <= 1 << 16:
                tile = tile.astype(np.uint16)          # a stable sort of these is a radix sort
            keep = keep[np.argsort(tile, kind="stable")]   # stable: by index within a tile

        def kept(a):
            return np.take(a, keep)

        self.tri_index = kept(cand)                    # (m,) int64 triangle ids, in processing order
        X_min, X_max = kept(xmin), kept(xmax)
        X = [kept(x) for x in X]
        Y = [kept(y) for y in Y]
        area2 = kept(area2)
        self.j0, self.j1 = kept(j0), kept(j1)          # (m,) int64 row range
        self.i0, self.i1 = kept(i0), kept(i1)          # (m,) int64 column range
        sigma = np.sign(area2)                         # +1 counter-clockwise (y up), -1 clockwise
        self.area2 = np.abs(area2)                     # (m,) int64, twice the snapped area in step^2 units
        area2f = self.area2.astype(np.float64)
        m = len(self.tri_index)

        # Edge k runs from vertex a = k+1 to b = k+2 (mod 3), opposite vertex k:
        #     E_k(X, Y) = sigma * ((Xb - Xa)(Y - Ya) - (Yb - Ya)(X - Xa))
        #               = alpha_k X + gamma_k Y + const_k,  > 0 inside.
        # At the sample of pixel (i, j), X = step*i + half, Y = step*j + half:
        #     E_k(i, j) = D_k i + G_k j + K_k,  D = alpha*step, G = gamma*step,
        #     K = const + tie + (alpha + gamma)*half,
        # where tie = 1 folds the top-left rule in: E == 0 counts as inside when
        # the interior normal (alpha, gamma) points to +x (a left edge) or, for a
        # horizontal edge, to -y (a top edge). E is exact in int64.
        D, G, K = [], [], []
        planes = np.empty((3, 3, m))                   # (3 [A, B, C], 3 [vertex], m)
        inv_area2 = 1.0 / area2f
        for k in range(3):
            va, vb = (k + 1) % 3, (k + 2) % 3
            dX = X[vb] - X[va]
            dY = Y[vb] - Y[va]
            alpha = -sigma * dY
            gamma = sigma * dX
            const = sigma * (dY * X[va] - dX * Y[va])
            tie = ((alpha > 0) | ((alpha == 0) & (gamma < 0))).astype(np.int64)
            D.append(alpha * step)
            G.append(gamma * step)
            K.append(const + tie + (alpha + gamma) * half)
            # Barycentric planes: bc_k(i, j) = E_k (no tie-break) / 2A
            #                                = A_k i + B_k j + C_k   (float64).
            np.multiply(D[k], inv_area2, out=planes[0, k])
            np.multiply(G[k], inv_area2, out=planes[1, k])
            np.multiply(K[k] - tie, inv_area2, out=planes[2, k])
        self._bc_planes = np.ascontiguousarray(planes.transpose(2, 0, 1))    # (m, 3, 3)
        self._bc_planes.flags.writeable = False        # handed out as it is (barycentric_planes)
        # Runs. Along a row j, E_k > 0 reads i >= lo_k where D_k > 0 and
        # i <= hi_k where D_k < 0:
        #     lo_k = nc // D + 1,   hi_k = -(nc // -D) - 1,   nc = -(G j + K),
        # so lo = max(q_low) + 1 and hi = -max(q_high) - 1 with q = nc // abs(D).
        # An edge with D = 0 (horizontal) bounds nothing inside the row range
        # Y in (Ymin, Ymax]: a bottom edge excludes exactly Y <= Ymin and a top
        # edge admits every Y <= Ymax. Along a column, the same with D and G
        # swapped over the column range X in [Xmin, Xmax), where a vertical
        # left edge admits X >= Xmin and a vertical right edge X < Xmax.
        # Built on first use (:meth:`_slots`): a UV map of tall triangles
        # needs only the column runs' slots, of wide ones only the rows'.
        self._edges = (D, G, K)
        self._slots_of = {}
        self._slots_lock = threading.Lock()
        # Columns with Xs in [Xmin, Xmax); a triangle is scanned by columns
        # when it has fewer of those than rows (longer runs, fewer of them).
        self.c0 = np.maximum(-((half - X_min) // step), 0)
        self.c1 = np.minimum(-((half - X_max) // step) - 1, width - 1)
        self.vertical = (self.c1 - self.c0) < (self.j1 - self.j0)

    def _slots(self, vertical: bool):
        """The bound slots of :func:`_run_slots` for column runs (``vertical``)
        or row runs, built once, on first use (the bake's threads share them)."""
        slots = self._slots_of.get(vertical)
        if slots is None:
            with self._slots_lock:
                slots = self._slots_of.get(vertical)
                if slots is None:
                    D, G, K = self._edges
                    slots = self._slots_of[vertical] = _run_slots(G, D, K) if vertical else _run_slots(D, G, K)
        return slots

    def barycentric_planes(self) -> np.ndarray:
        """``(t, 3, 3) float64``: for every input triangle, the planes of its
        barycentrics in pixel indices, ``bc[v] = P[0, v] * i + P[1, v] * j +
        P[2, v]`` at the sample of pixel ``(i, j)`` (of the snapped triangle).
        Zero for triangles that cover nothing. When every input triangle is
        kept, in order, the rasterizer's own (read-only) array, not a copy."""
        if self.order == "index" and len(self.tri_index) == self.n_triangles:
            return self._bc_planes                     # tri_index is then 0, 1, ... n - 1
        out = np.zeros((self.n_triangles, 3, 3))
        out[self.tri_index] = self._bc_planes
        return out

    # ------------------------------------------------------------------ spans
    def _items(self, rows, max_samples):
        """Work items for the rows ``rows = (r0, r1)`` (all if None):
        ``(setup (n,), vertical (n,) bool, start (n,), count (n,), cost (n,))``
        in processing order. An item is a block of consecutive rows
        (or columns, if vertical) of one triangle, of about ``max_samples``
        candidate samples at most; small triangles have one item."""
        r0, r1 = (0, self.height) if rows is None else (int(rows[0]), int(rows[1]))
        sel = np.flatnonzero((self.j1 >= r0) & (self.j0 < r1))
        jlo = np.maximum(self.j0[sel], r0)
        jhi = np.minimum(self.j1[sel], r1 - 1)
        vertical = self.vertical[sel]
        lo = np.where(vertical, self.c0[sel], jlo)                 # the lines scanned
        hi = np.where(vertical, self.c1[sel], jhi)
        across = np.where(vertical, jhi - jlo, self.i1[sel] - self.i0[sel]) + 1   # samples per line
        n_lines = hi - lo + 1
        per_item = np.maximum(max_samples // across, 1)
        n_items = -(-n_lines // per_item)
        item = np.repeat(np.arange(len(sel)), n_items)
        block = np.arange(len(item)) - np.repeat(np.cumsum(n_items) - n_items, n_items)
        start = lo[item] + block * per_item[item]
        count = np.minimum(per_item[item], hi[item] - start + 1)
        return sel[item], vertical[item], start, count, count * across[item]

    def spans(self, rows=None, max_samples: int = DEFAULT_MAX_SAMPLES,
              barycentrics: bool = False) -> Iterator[Spans]:
        """Yield :class:`Spans` chunks, each of about ``max_samples`` candidate
        samples, the chunks in processing order (ascending triangle index
        unless ``order="tiles"``).

        Within a chunk, row runs and column runs come as two :class:`Spans`
        (so triangle order holds between chunks, not inside one). ``rows =
        (r0, r1)`` restricts the work to pixel rows ``r0 <= j < r1`` (the image
        is cut into bands that way, for threads).
        """
        max_samples = max(int(max_samples), 1)
        band = (0, self.height) if rows is None else (max(int(rows[0]), 0), min(int(rows[1]), self.height))
        setup, vertical, start, count, cost = self._items(band, max_samples)
        if len(setup) == 0:
            return
        chunk_of = (np.cumsum(cost) - 1) // max_samples
        cuts = np.flatnonzero(np.diff(chunk_of)) + 1
        bounds = np.concatenate([[0], cuts, [len(setup)]])
        for c in range(len(bounds) - 1):
            part = slice(bounds[c], bounds[c + 1])
            v = vertical[part]
            for kind in (False, True):
                pick = v == kind
                if pick.any():
                    sp = self._chunk_spans(setup[part][pick], start[part][pick], count[part][pick],
                                           kind, band, barycentrics)
                    if sp is not None:
                        yield sp

    def _chunk_spans(self, t, first, count, vertical, band, barycentrics):
        """Runs of items (set-up index ``t (n,)``, first line ``first (n,)``,
        number of lines ``count (n,)``), along rows or, if ``vertical``,
        along columns clipped to the rows of ``band``."""
        t_line = np.repeat(t, count)                               # (P,) set-up index of each run
        line = np.repeat(first - (np.cumsum(count) - count), count)
        line += np.arange(len(t_line))                             # (P,) its row (or column)
        q = []
        for gN, kN, den in self._slots(vertical):
            nc = gN[t_line] * line
            nc += kN[t_line]
            q.append(np.floor_divide(nc, den[t_line], out=nc))    # exact floor division
        lo = np.maximum(q[0], q[1])
        lo += 1
        hi = np.maximum(q[2], q[3])                               # hi = min_k(-q_k - 1)
        np.negative(hi, out=hi)
        hi -= 1
        if vertical:
            np.maximum(lo, band[0], out=lo)
            np.minimum(hi, band[1] - 1, out=hi)
        else:
            np.maximum(lo, 0, out=lo)
            np.minimum(hi, self.width - 1, out=hi)
        length = hi - lo
        length += 1
        good = length > 0
        if not good.all():
            t_line, line, lo, length = t_line[good], line[good], lo[good], length[good]
        if len(t_line) == 0:
            return None
        i0, j0 = (line, lo) if vertical else (lo, line)
        bc0 = dbc = None
        if barycentrics:
            planes = self._bc_planes[t_line]                       # (s, 3, 3)
            dbc = planes[:, 1 if vertical else 0]
            bc0 = planes[:, 0] * i0[:, None]
            bc0 += planes[:, 1] * j0[:, None]
            bc0 += planes[:, 2]
        return Spans(self.tri_index[t_line], i0, j0, length, vertical, bc0, dbc)

    # -------------------------------------------------------------- fragments
    def fragments(self, rows=None, max_samples: int = DEFAULT_MAX_SAMPLES,
                  barycentrics: bool = True) -> Iterator[Fragments]:
        """Yield :class:`Fragments` (covered samples) in ascending triangle
        order (with ``order="tiles"``: chunk by chunk in tile order)."""
        pending = []
        for sp in self.spans(rows, max_samples, barycentrics):
            rep, off, pixel = sp.samples(self.width)
            bc = None
            if barycentrics:
                bc = (sp.bc0[rep] + sp.dbc[rep] * off[:, None].astype(np.float64)).astype(np.float32)
            frag = Fragments(pixel, sp.tri[rep], bc)
            if self.order != "index":
                yield frag
                continue
            # A chunk may come as row runs then column runs: merge the two
            # back into triangle order.
            if pending and frag.tri[0] >= pending[-1].tri[-1]:
                yield _merge(pending)
                pending = []
            pending.append(frag)
        if pending:
            yield _merge(pending)

    # --------------------------------------------------------------- coverage
    def coverage(self, rows=None, owner: np.ndarray | None = None,
                 max_samples: int = DEFAULT_MAX_SAMPLES) -> Coverage:
        """Which triangle covers each pixel; later (higher index) wins.

        ``owner`` may be given as an ``int32`` array to fill, holding -1 in
        the rows ``rows``: ``(height, width)`` (only those rows are written)
        or ``(r1 - r0, width)``, the band alone. Returns a :class:`Coverage`
        whose ``overlap`` counts the pixels of ``rows`` covered more than once.
        """
        r0, r1 = (0, self.height) if rows is None else (int(rows[0]), int(rows[1]))
        if owner is None:
            owner = np.full((self.height, self.width), -1, dtype=np.int32)
        local = owner.shape[0] == r1 - r0 and owner.shape[0] != self.height
        band = owner if local else owner[r0:r1]
        # Indices into ``flat``: the band's own when ``owner`` is the band alone.
        flat = band.reshape(-1) if local else owner.reshape(-1)
        shift = r0 * self.width if local else 0
        samples = 0
        # Fast path: plain writes, then a check. Duplicate indices leave the
        # winner unspecified, but if the number of covered pixels equals the
        # number of samples, no pixel was covered twice.
        for sp in self.spans((r0, r1), max_samples):
            rep, _, pixel = sp.samples(self.width)
            pixel -= shift
            flat[pixel] = sp.tri[rep]
            samples += len(pixel)
        covered = int(np.count_nonzero(band >= 0))
        if covered == samples:
            return Coverage(owner, 0, samples)
        # Overlaps: redo, keeping the maximum explicitly.
        band[...] = -1
        multi = np.zeros((r1 - r0) * self.width, dtype=bool)
        base = r0 * self.width
        for fr in self.fragments((r0, r1), max_samples, barycentrics=False):
            tri = fr.tri.astype(np.int32)
            pixel = fr.pixel - shift
            prev = flat[pixel]
            multi[fr.pixel[prev >= 0] - base] = True
            want = np.maximum(prev, tri)
            flat[pixel] = want
            lost = flat[pixel] != want                     # a duplicate inside the chunk
            if lost.any():
                np.maximum.at(flat, pixel[lost], want[lost])
                multi[fr.pixel[lost] - base] = True
        return Coverage(owner, int(np.count_nonzero(multi)), samples)


def _run_slots(A, B, K):
    """Bound slots for runs along the variable with coefficients ``A`` (three
    (m,) arrays, one per edge) at fixed values of the variable with ``B``:
    two lower-bound slots (A > 0) and two upper-bound slots (A < 0), each
    ``(-B, -K, abs(A))`` as (m,) int64 arrays; an unused slot gets nc =
    -2**61 (no bound). Every triangle has one or two edges of each kind along
    a line (an edge with A = 0 bounds nothing inside the line range)."""
    m = len(A[0])
    # (3m + 1,) each: the three edges, then the values of an unused slot.
    no_bound = -(1 << 61)
    neg_b = np.concatenate([np.negative(b) for b in B] + [[0]])
    neg_k = np.concatenate([np.negative(k) for k in K] + [[no_bound]])
    den = np.concatenate([np.abs(a) for a in A] + [[1]])
    slots = []
    for side in ([a > 0 for a in A], [a < 0 for a in A]):
        # The first and the last edge of this kind, as flat indices; the last
        # is the unused slot when it is the first (one edge of this kind).
        first = np.where(side[0], 0, np.where(side[1], 1, 2))
        last = np.where(side[2], 2, np.where(side[1], 1, 0))
        base = np.arange(m)
        second = np.where(last != first, last * m + base, 3 * m)
        first = first * m + base
        for at in (first, second):
            slots.append((np.take(neg_b, at), np.take(neg_k, at), np.take(den, at)))
    return slots


def _merge(frags):
    """Fragments of one chunk (row runs, then column runs) in triangle order."""
    if len(frags) == 1:
        return frags[0]
    tri = np.concatenate([f.tri for f in frags])
    order = np.argsort(tri, kind="stable")
    pixel = np.concatenate([f.pixel for f in frags])[order]
    bc = None if frags[0].bc is None else np.concatenate([f.bc for f in frags])[order]
    return Fragments(pixel, tri[order], bc)


def expand(length: np.ndarray):
    """Span lengths to samples.

    ``length (s,) int64`` -> ``(rep (k,) int64, off (k,) int64)`` where
    ``k = length.sum()``, ``rep`` is the span of each sample and ``off`` its
    offset within the span.
    """
    k = int(length.sum())
    rep = np.repeat(np.arange(len(length)), length)
    first = np.cumsum(length) - length
    off = np.arange(k, dtype=np.int64)
    off -= np.take(first, rep)
    return rep, off


def rasterize(pixel_tris, width: int, height: int, *, barycentrics: bool = True,
              max_samples: int = DEFAULT_MAX_SAMPLES) -> Iterator[Fragments]:
    """Covered samples of triangles in pixel space.

    ``pixel_tris (t, 3, 2) float64``: vertex coordinates in pixel space (pixel
    ``(i, j)`` has its centre at ``(i + 0.5, j + 0.5)``). Yields
    :class:`Fragments` ``(pixel (k,) int64, tri (k,) int64, bc (k, 3)
    float32)`` chunks in ascending triangle order, each from about
    ``max_samples`` candidate samples. See the module docstring for the
    coverage rule.
    """
    yield from Rasterizer(pixel_tris, width, height).fragments(None, max_samples, barycentrics)


def coverage(pixel_tris, width: int, height: int) -> Coverage:
    """:meth:`Rasterizer.coverage` of the whole image."""
    return Rasterizer(pixel_tris, width, height).coverage()

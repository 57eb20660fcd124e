"""The texture's margin fill (spec 6, "Margin") and the texel plumbing that
the bake (:mod:`lib_shading.bake`) and its live relight
(:mod:`lib_shading.relight`) share: the 16-byte texel view and the threaded
map over blocks. It imports nothing of the project, so both build on it.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np

#: The margin fill gathers at the uncovered texels of a block of rows
#: instead of sweeping the whole block when fewer than 1 in this many are
#: uncovered (a gather costs several times a dense element operation).
SPARSE_MARGIN_RATIO = 8

#: One RGBA float32 texel as a single 16-byte item, to move texels with one gather.
TEXEL = np.dtype("V16")


#: Texels per block of rows of the margin fill (at least MARGIN_BLOCK_REACHES
#: reaches tall, so the halo of ``margin`` rows above and below adds little).
MARGIN_BLOCK_TEXELS = 1 << 18
MARGIN_BLOCK_REACHES = 8


def fill_margin(image: np.ndarray, covered: np.ndarray, margin: int, *, threads: int = 1,
                progress=None) -> int:
    """Fill the uncovered texels near covered ones, in place.

    - ``image`` ``(H, W, 4) float32``: RGBA, alpha 1 on covered texels.
    - ``covered`` ``(H, W) bool``.
    - ``margin``: the reach in texels (Euclidean distance between texel
      centres, ``<= margin``).

    Each uncovered texel within reach gets the RGBA of its nearest covered
    texel (ties: the lower row, then the lower column), so alpha 1. Exact: a
    separable distance transform, first along each row (the nearest covered
    texel left or right, by running maxima and minima), then across rows
    over the ``2 margin + 1`` row offsets. Returns the number of texels
    filled. This is the NumPy implementation; :func:`bake_texture` accepts
    another (``margin_filler``), for example OpenImageIO's push-pull fill.

    The image is filled in blocks of rows, each with its own work arrays over
    the block and ``margin`` rows of halo above and below: blocks with no
    uncovered texel cost a count, and no work array is image-sized (fresh
    image-sized arrays cost more in page faults than the fill itself).
    """
    h, w = covered.shape
    m = int(margin)
    if m <= 0 or not covered.any() or covered.all():
        return 0
    # The minimisation over the row offsets dy uses the key
    #     (dy^2 + dx(j + dy)^2) << bits  |  (dy + m)
    # (dx: distance along the row to that row's nearest covered texel), so
    # the smallest key is the nearest covered texel, then the lowest row.
    bits = (2 * m).bit_length()
    far = (m * m + 1) << bits                                 # "beyond reach", with room below the top
    top = far + (m * m << bits) + 2 * m
    key_dtype = next(dt for dt in (np.uint16, np.int32, np.int64) if top <= np.iinfo(dt).max)
    col_dtype = np.int16 if 2 * w + m + 2 < np.iinfo(np.int16).max else np.int32
    low_mask = (1 << bits) - 1
    within = key_dtype((m * m << bits) + low_mask)
    texels = image.reshape(-1).view(TEXEL)                    # (H * W,) 16-byte RGBA items
    block = max(1, min(h, max(MARGIN_BLOCK_TEXELS // max(w, 1), MARGIN_BLOCK_REACHES * m)))
    blocks = [(r, min(r + block, h)) for r in range(0, h, block)]

    def fill_block(k):
        r0, r1 = blocks[k]
        uncovered = ~covered[r0:r1]
        n_unc = int(np.count_nonzero(uncovered))
        if not n_unc:
            return 0
        # Along the rows of the block and its halo: the nearest covered texel
        # in the same row; keys over rows r0 - m .. r1 + m (beyond the image: far).
        h0, h1 = max(r0 - m, 0), min(r1 + m, h)
        near_col, dx = _nearest_in_row(covered[h0:h1], m, col_dtype)     # (h1 - h0, W)
        keys = np.full((r1 - r0 + 2 * m, w), far, dtype=key_dtype)
        keys[h0 - r0 + m:h1 - r0 + m] = np.where(dx <= m, (dx.astype(key_dtype) ** 2) << key_dtype(bits), far)
        del dx
        # Across the rows: the best of the 2m + 1 row offsets.
        if n_unc * SPARSE_MARGIN_RATIO < uncovered.size:
            # Few uncovered texels (a well-packed UV map): the same minimum,
            # gathered at those texels only, not over the whole block.
            keys_flat = keys.reshape(-1)
            tj, ti = np.nonzero(uncovered)
            at = (tj + m) * w + ti                                  # (U,) flat index in keys
            best = np.full(len(at), top, dtype=key_dtype)
            for dy in range(-m, m + 1):
                np.minimum(best, keys_flat[at + dy * w] + key_dtype((dy * dy << bits) + dy + m), out=best)
            reach = best <= within
            tj, ti, best = tj[reach], ti[reach], best[reach]
        else:
            n = r1 - r0
            best = np.full((n, w), top, dtype=key_dtype)
            cand = np.empty_like(best)
            for dy in range(-m, m + 1):
                np.add(keys[m + dy:m + dy + n], key_dtype((dy * dy << bits) + dy + m), out=cand)
                np.minimum(best, cand, out=best)
            tj, ti = np.nonzero(uncovered & (best <= within))
            best = best[tj, ti]
        if len(tj) == 0:
            return 0
        sj = tj + r0 + (best & key_dtype(low_mask)).astype(np.int64) - m    # the source texel's row
        si = near_col[sj - h0, ti].astype(np.int64)                        # ... and column
        texels[(tj + r0) * w + ti] = texels[sj * w + si]     # RGBA of a covered texel: alpha 1
        return len(tj)

    filled = map_threads(fill_block, len(blocks), threads,
                  None if progress is None else (lambda done: progress(done / len(blocks))))
    return int(sum(filled))


def _nearest_in_row(covered: np.ndarray, reach: int, dtype):
    """For ``covered (r, W) bool``: ``(col (r, W) dtype, dist (r, W))`` of the
    nearest covered texel in the same row (the left one on a tie); ``col``
    is -1 where none lies within ``reach``.

    The distances to the left and to the right come from min-plus doubling:
    ``d = min(d, shift(d, s) + s)`` for ``s = 1, 2, 4, ...`` gives, after the
    steps up to ``s``, the exact distance to the nearest covered texel less
    than ``2 s`` away (others keep a value above ``reach``): log2(reach)
    steps on small integers.
    """
    w = covered.shape[1]
    cap = reach + 1
    small = np.uint8 if 3 * reach + 2 < 255 else np.uint16
    left = np.where(covered, small(0), small(cap))          # distance to a covered texel at or left of i
    right = left.copy()                                      # ... at or right of i
    s = 1
    while s <= reach and s < w:
        np.minimum(left[:, s:], left[:, :-s] + small(s), out=left[:, s:])
        np.minimum(right[:, :-s], right[:, s:] + small(s), out=right[:, :-s])
        s *= 2
    dist = np.minimum(left, right)
    cols = np.arange(w, dtype=dtype)[None, :]
    col = np.where(left <= right, cols - left.astype(dtype), cols + right.astype(dtype))
    col[dist > reach] = -1
    return col, dist


def map_threads(fn, n, threads, progress=None):
    """``[fn(k) for k in range(n)]``, on ``threads`` threads."""
    if threads > 1 and n > 1:
        with ThreadPoolExecutor(max_workers=threads) as pool:
            out = []
            for k, value in enumerate(pool.map(fn, range(n))):
                out.append(value)
                if progress is not None:
                    progress(k + 1)
            return out
    out = []
    for k in range(n):
        out.append(fn(k))
        if progress is not None:
            progress(k + 1)
    return out

"""A bounding volume hierarchy over world-space triangles, built in NumPy.

The build (:func:`build`) is top-down and vectorised per level:

1. **Reference splitting.** A triangle much larger than the scene's typical
   triangle (a floor quad under a detailed object) would give every node that
   holds it a box reaching across the scene. Each such triangle is cut by
   midpoint subdivision (``4**k`` pieces, ``k`` chosen so that a piece's
   extent is at most ``scene extent / SPLIT_GRID``) and every piece becomes a
   *reference* to the original triangle with the piece's own, tight, box
   (early split clipping, Ernst and Greiner 2007). The references of one
   triangle may land in different leaves; a query tests the original
   triangle, so the result is exact.
2. **Morton order.** The references' box centres are sorted along a 63-bit
   Morton curve (21 bits per axis): references close in space are close in
   the order, so every node of the tree is a contiguous range of it.
3. **SAH splits along the curve.** Each node of a level with more than
   ``SAH_MIN`` references is cut at the best of ``SAH_CUTS - 1`` evenly
   spaced positions of its range by the surface area heuristic
   (``area(left) * n_left + area(right) * n_right``); the boxes of the
   candidate pieces come from one ``np.minimum.reduceat`` /
   ``np.maximum.reduceat`` over all nodes of the level, then a prefix and
   suffix accumulation. A smaller node is cut the same way over
   ``LEAF_SIZE + 1`` pieces. A node of at most ``LEAF_SIZE`` references is a
   leaf.

Layout (all C-contiguous; ``m`` internal nodes, ``l`` leaves, ``r``
references, ``t`` triangles):

- ``origin``      ``(3,) float64``  subtracted from every position (scene box
  centre), so world coordinates far from 0 keep their float32 precision.
- ``tri``         ``(t, 3, 3) float32`` vertices relative to ``origin``.
- ``child_boxes`` ``(m, 12) float32`` the boxes of a node's two children,
  ``lo_L, hi_L, lo_R, hi_R`` (a node's own box is never needed: the root's
  is ``bounds``; testing both children at their parent halves the gathers).
- ``children``    ``(m, 2) int32``  a child ``c >= 0`` is internal node
  ``c``; ``c < 0`` is leaf ``~c``.
- ``leaf_start``  ``(l + 1,) int32`` leaf ``k`` holds references
  ``leaf_start[k]:leaf_start[k + 1]`` (leaves tile the reference order).
- ``ref_tri``     ``(r,) int32``    the triangle of each reference.

The queries read the tree's 4-wide form (:func:`_collapse4`, derived from
the binary one when the :class:`BVH` is made: a wide node's four slots are
its binary node's grandchildren; half the levels, so half the traversal
steps): ``wide_boxes (24, w) float32``, ``wide_children (4, w) int32``,
``wide_depth`` its levels. Bytes per triangle a query reads (``nbytes``):
about 62 with ``LEAF_SIZE = 4`` and few split references. Node 0 is the
root. ``depth`` is the binary tree's levels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: At most this many references in a leaf.
LEAF_SIZE = 4

#: Candidate cuts per node: the node's range is split into this many pieces.
SAH_CUTS = 32

#: A node of more references than this is cut by the SAH over SAH_CUTS
#: pieces of its range; a smaller one over LEAF_SIZE + 1 pieces.
SAH_MIN = 24

#: A triangle's references have an extent of at most the scene's largest
#: extent divided by this.
SPLIT_GRID = 32

#: At most this many subdivision levels per triangle (4**6 = 4096 pieces).
MAX_SPLIT_LEVEL = 6

#: Split references may add at most this fraction of the triangle count.
SPLIT_BUDGET = 1.0


@dataclass
class BVH:
    """A built hierarchy (see the module docstring for the layout)."""

    origin: np.ndarray
    tri: np.ndarray
    child_boxes: np.ndarray
    children: np.ndarray
    leaf_start: np.ndarray
    ref_tri: np.ndarray
    bounds: np.ndarray          # (2, 3) float32: the root's box, lo and hi
    depth: int

    def __post_init__(self):
        # Structure-of-arrays copies the traversal reads (one contiguous row
        # per component: NumPy gathers those fastest).
        self.tri_soa = np.ascontiguousarray(self.tri.reshape(-1, 9).T)
        self.wide_boxes, self.wide_children, self.wide_depth = _collapse4(self.child_boxes, self.children)

    @property
    def n_triangles(self) -> int:
        return int(self.tri.shape[0])

    @property
    def nbytes(self) -> int:
        """Bytes of the arrays a query reads."""
        return int(sum(a.nbytes for a in (self.tri_soa, self.wide_boxes, self.wide_children,
                                          self.leaf_start, self.ref_tri)))

    def bytes_per_triangle(self) -> float:
        return self.nbytes / max(1, self.n_triangles)


def _collapse4(child_boxes: np.ndarray, children: np.ndarray):
    """The 4-wide tree of a binary one: ``(boxes (24, w) float32, kids (4, w)
    int32, depth)``.

    Wide node ``i`` stands for a binary node; its four slots are its
    children's children where a child is internal, the child itself where
    it is a leaf (and then an empty slot: box ``+inf..-inf``, never hit).
    Row ``6 j + a`` of ``boxes`` is slot ``j``'s low (``a < 3``) or high
    (``a >= 3``) bound on axis ``a % 3``; a kid ``c >= 0`` is wide node
    ``c``, ``c < 0`` leaf ``~c``. ``depth`` is the wide tree's number of
    levels.
    """
    m = children.shape[0]
    empty = np.r_[[np.inf] * 3, [-np.inf] * 3].astype(np.float32)
    slot_box = np.empty((m, 4, 6), dtype=np.float32)
    slot_kid = np.empty((m, 4), dtype=np.int64)
    for c in range(2):
        k = children[:, c].astype(np.int64)
        inner = k >= 0
        kk = np.where(inner, k, 0)
        for g in range(2):
            j = 2 * c + g
            gb = child_boxes[kk, 6 * g:6 * g + 6]
            own = child_boxes[:, 6 * c:6 * c + 6]
            slot_box[:, j] = np.where(inner[:, None], gb, own if g == 0 else empty)
            slot_kid[:, j] = np.where(inner, children[kk, g], k if g == 0 else -1)
    # The binary nodes that are wide nodes: the root, then the internal
    # kids of wide nodes, level by level.
    wide_of = np.full(m, -1, dtype=np.int64)
    level = np.array([0], dtype=np.int64)
    order, depth = [], 0
    n_wide = 0
    while level.size:
        depth += 1
        wide_of[level] = n_wide + np.arange(level.size)
        n_wide += level.size
        order.append(level)
        kids = slot_kid[level].ravel()
        level = kids[kids >= 0]
    order = np.concatenate(order)
    kid = slot_kid[order]
    kid = np.where(kid >= 0, wide_of[np.maximum(kid, 0)], kid)
    boxes = np.ascontiguousarray(slot_box[order].reshape(-1, 24).T)
    return boxes, np.ascontiguousarray(kid.T.astype(np.int32)), depth


def _part1by2(v: np.ndarray) -> np.ndarray:
    """Spread the low 21 bits of ``v`` (uint64) to every third bit."""
    v = v & np.uint64(0x1FFFFF)
    v = (v | (v << np.uint64(32))) & np.uint64(0x1F00000000FFFF)
    v = (v | (v << np.uint64(16))) & np.uint64(0x1F0000FF0000FF)
    v = (v | (v << np.uint64(8))) & np.uint64(0x100F00F00F00F00F)
    v = (v | (v << np.uint64(4))) & np.uint64(0x10C30C30C30C30C3)
    v = (v | (v << np.uint64(2))) & np.uint64(0x1249249249249249)
    return v


def morton_codes(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """63-bit Morton codes ``(n,) uint64`` of ``points (n, 3)`` in the box ``lo..hi``."""
    ext = np.maximum(hi - lo, 1e-30)
    q = np.clip((points - lo) / ext * 2097151.0, 0.0, 2097151.0).astype(np.uint64)
    return (_part1by2(q[:, 0]) << np.uint64(2)) | (_part1by2(q[:, 1]) << np.uint64(1)) | _part1by2(q[:, 2])


def _split_large(tri: np.ndarray):
    """References of the triangles ``tri (t, 3, 3) float32``: ``(lo, hi, ref_tri)``.

    A triangle whose box extent exceeds the scene extent / ``SPLIT_GRID`` is
    replaced by the boxes of its midpoint-subdivision pieces.
    """
    t = tri.shape[0]
    lo = np.minimum(np.minimum(tri[:, 0], tri[:, 1]), tri[:, 2])
    hi = np.maximum(np.maximum(tri[:, 0], tri[:, 1]), tri[:, 2])
    ids = np.arange(t, dtype=np.int32)
    if t == 0:
        return lo, hi, ids
    scene = float(np.max(_colmax(hi) - _colmin(lo)))
    ext = (hi - lo).max(axis=1)
    limit = scene / SPLIT_GRID
    with np.errstate(divide="ignore", invalid="ignore"):
        level = np.ceil(np.log2(np.maximum(ext / max(limit, 1e-30), 1.0))).astype(np.int64)
    level = np.minimum(level, MAX_SPLIT_LEVEL)
    # Respect the budget: lower the deepest levels first.
    while (extra := int(np.sum(4 ** level[level > 0] - 1))) > SPLIT_BUDGET * t:
        top = level.max()
        level[level == top] -= 1
    big = np.nonzero(level > 0)[0]
    if big.size == 0:
        return lo, hi, ids
    pieces = tri[big].astype(np.float32)
    owner = big.astype(np.int32)
    need = level[big]
    done_lo, done_hi, done_id = [lo[level == 0]], [hi[level == 0]], [ids[level == 0]]
    k = 0
    while pieces.shape[0]:
        finished = need <= k
        if finished.any():
            f = pieces[finished]
            done_lo.append(np.minimum(np.minimum(f[:, 0], f[:, 1]), f[:, 2]))
            done_hi.append(np.maximum(np.maximum(f[:, 0], f[:, 1]), f[:, 2]))
            done_id.append(owner[finished])
        keep = ~finished
        pieces, owner, need = pieces[keep], owner[keep], need[keep]
        if not pieces.shape[0]:
            break
        a, b, c = pieces[:, 0], pieces[:, 1], pieces[:, 2]
        ab, bc, ca = (a + b) * 0.5, (b + c) * 0.5, (c + a) * 0.5
        pieces = np.concatenate([np.stack(s, axis=1) for s in
                                 ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))])
        owner = np.tile(owner, 4)
        need = np.tile(need, 4)
        k += 1
    return np.concatenate(done_lo), np.concatenate(done_hi), np.concatenate(done_id)


def _colmin(x: np.ndarray) -> np.ndarray:
    """Per-column minimum of ``(n, 3)`` (NumPy reduces a strided axis slowly)."""
    return np.array([x[:, i].min() for i in range(3)], dtype=x.dtype)


def _colmax(x: np.ndarray) -> np.ndarray:
    return np.array([x[:, i].max() for i in range(3)], dtype=x.dtype)


def _half_area(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    d = np.maximum(hi - lo, 0.0)
    return d[..., 0] * d[..., 1] + d[..., 1] * d[..., 2] + d[..., 2] * d[..., 0]


def build(triangles, origin=None) -> BVH:
    """Build a :class:`BVH` over ``triangles (t, 3, 3)`` world-space vertices.

    ``triangles`` may be float64 or float32; ``origin (3,)`` defaults to the
    centre of their box. Degenerate triangles are kept (a query never hits
    them: their determinant is 0). Non-finite vertices are not allowed.
    """
    tw = np.asarray(triangles, dtype=np.float64).reshape(-1, 3, 3)
    if not np.isfinite(tw).all():
        raise ValueError("triangle vertices must be finite")
    t = tw.shape[0]
    if origin is None:
        v = tw.reshape(-1, 3)
        origin = (_colmin(v) + _colmax(v)) * 0.5 if t else np.zeros(3)
    origin = np.asarray(origin, dtype=np.float64)
    tri = np.empty(tw.shape, dtype=np.float32)
    np.subtract(tw, origin, out=tri, casting="same_kind")
    lo, hi, ref_tri = _split_large(tri)
    r = ref_tri.shape[0]
    if r == 0:
        empty_box = np.array([[np.inf] * 3, [-np.inf] * 3], dtype=np.float32)
        return BVH(origin, tri, np.tile(np.r_[empty_box[0], empty_box[1]], 2)[None, :].astype(np.float32),
                   np.array([[-1, -1]], dtype=np.int32), np.zeros(2, dtype=np.int32),
                   np.zeros(0, dtype=np.int32), empty_box, 1)
    blo, bhi = _colmin(lo), _colmax(hi)
    order = np.argsort(morton_codes((lo + hi) * 0.5, blo, bhi), kind="stable")
    lo, hi, ref_tri = lo[order], hi[order], ref_tri[order].astype(np.int32)

    # Frontier of internal nodes to split: ranges [s, e) with e - s >= 2.
    boxes, kids = [], []
    leaves = []                  # (start) of each leaf, in creation order
    n_int = 1
    fs = np.array([0], dtype=np.int64)
    fe = np.array([r], dtype=np.int64)
    fid = np.array([0], dtype=np.int64)
    depth = 1
    if r == 1:
        # One reference: a root whose two children are the same leaf.
        box = np.r_[lo[0], hi[0], lo[0], hi[0]].astype(np.float32)
        return BVH(origin, tri, box[None, :], np.array([[-1, -1]], dtype=np.int32),
                   np.array([0, 1], dtype=np.int32), ref_tri, np.stack([blo, bhi]), 2)
    # One padding row, so that ``reduceat`` may be given the index r.
    # Rows per component: ``reduceat`` along a contiguous axis is fastest.
    lo_p = np.ascontiguousarray(np.concatenate([lo, lo[-1:]]).T)
    hi_p = np.ascontiguousarray(np.concatenate([hi, hi[-1:]]).T)

    def seg_min(bnd):
        return np.minimum.reduceat(lo_p, bnd, axis=1).T

    def seg_max(bnd):
        return np.maximum.reduceat(hi_p, bnd, axis=1).T
    n_leaf = 0
    K = SAH_CUTS
    while fs.size:
        depth += 1
        n = fe - fs
        mid = (fs + fe) // 2
        lbox = np.empty((fs.size, 6), dtype=np.float32)
        rbox = np.empty((fs.size, 6), dtype=np.float32)
        # SAH over SAH_CUTS pieces on large nodes, over LEAF_SIZE + 1 pieces
        # on small ones (every internal node has more than LEAF_SIZE
        # references, so the pieces are never empty).
        big = n > SAH_MIN
        for sel, K in ((big, SAH_CUTS), (~big, LEAF_SIZE + 1)):
            if not sel.any():
                continue
            # Pieces s + floor(j n / K), j = 0..K-1, then the end: one reduceat.
            ss, nn = fs[sel], n[sel]
            bnd = (ss[:, None] + (np.arange(K + 1)[None, :] * nn[:, None]) // K).ravel()
            seg_lo = seg_min(bnd).reshape(-1, K + 1, 3)[:, :K]
            seg_hi = seg_max(bnd).reshape(-1, K + 1, 3)[:, :K]
            cnt = bnd.reshape(-1, K + 1) - ss[:, None]
            pre_lo = np.minimum.accumulate(seg_lo, axis=1)
            pre_hi = np.maximum.accumulate(seg_hi, axis=1)
            suf_lo = np.minimum.accumulate(seg_lo[:, ::-1], axis=1)[:, ::-1]
            suf_hi = np.maximum.accumulate(seg_hi[:, ::-1], axis=1)[:, ::-1]
            # Cut after piece c (c = 0..K-2): left = pieces 0..c, right = c+1..K-1.
            nl = cnt[:, 1:K]
            cost = (_half_area(pre_lo[:, :-1], pre_hi[:, :-1]) * nl
                    + _half_area(suf_lo[:, 1:], suf_hi[:, 1:]) * (nn[:, None] - nl))
            bst = np.argmin(cost, axis=1)
            rows = np.arange(ss.size)
            mid[sel] = ss + nl[rows, bst]
            lbox[sel] = np.concatenate([pre_lo[rows, bst], pre_hi[rows, bst]], axis=1)
            rbox[sel] = np.concatenate([suf_lo[rows, bst + 1], suf_hi[rows, bst + 1]], axis=1)
        # Children: leaves or new internal nodes.
        cs = np.stack([fs, mid], axis=1)
        ce = np.stack([mid, fe], axis=1)
        is_leaf = (ce - cs) <= LEAF_SIZE
        codes = np.empty(cs.shape, dtype=np.int64)
        nl_new = int(is_leaf.sum())
        codes[is_leaf] = ~(n_leaf + np.arange(nl_new))
        leaves.append(cs[is_leaf])
        n_leaf += nl_new
        ni_new = int((~is_leaf).sum())
        codes[~is_leaf] = n_int + np.arange(ni_new)
        n_int += ni_new
        boxes.append((fid, np.concatenate([lbox, rbox], axis=1)))
        kids.append((fid, codes))
        fs, fe, fid = cs[~is_leaf], ce[~is_leaf], codes[~is_leaf]
    child_boxes = np.empty((n_int, 12), dtype=np.float32)
    children = np.empty((n_int, 2), dtype=np.int64)
    for (ids, b), (_, c) in zip(boxes, kids):
        child_boxes[ids] = b
        children[ids] = c
    leaf_starts = np.concatenate(leaves)
    # Leaves tile [0, r): renumber them in reference order.
    order = np.argsort(leaf_starts, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    neg = children < 0
    children[neg] = ~rank[~children[neg]]
    leaf_start = np.concatenate([leaf_starts[order], [r]]).astype(np.int32)
    return BVH(origin, tri, child_boxes, children.astype(np.int32), leaf_start, ref_tri,
               np.stack([blo, bhi]).astype(np.float32), depth)


__all__ = ["BVH", "build", "morton_codes", "LEAF_SIZE", "SAH_CUTS", "SPLIT_GRID"]

"""lib_shading.raster: coverage, barycentrics, overlap and chunking (bpy-free).

The vectorised rasterizer is checked against the lecture's scanline oracle
(``lib_shading.evaluation.scanline``: pure Python, exact rational coverage, the lecture's
edge-then-span formulas), and against coverage computed by hand.

Coordinates: pixel space, pixel (i, j) has its centre at (i + 0.5, j + 0.5),
row 0 at the bottom; flat index j * W + i.
"""

import numpy as np
import pytest

from lib_shading import raster
from lib_shading.evaluation import scanline

TOL = 1e-5      # float32 barycentrics against the float64 oracle, values in [0, 1]
W, H = 23, 17   # not powers of two, not square


# ----------------------------------------------------------------- helpers

def fragments(tris, width=W, height=H, **kwargs):
    """All fragments as (pixel (k,), tri (k,), bc (k, 3) float64)."""
    pix, tri, bc = [np.zeros(0, np.int64)], [np.zeros(0, np.int64)], [np.zeros((0, 3))]
    for fr in raster.rasterize(tris, width, height, **kwargs):
        pix.append(fr.pixel)
        tri.append(fr.tri)
        bc.append(fr.bc.astype(np.float64))
    return np.concatenate(pix), np.concatenate(tri), np.concatenate(bc)


def covered_set(tris, width=W, height=H):
    pix, tri, _ = fragments(tris, width, height)
    return {(int(p) % width, int(p) // width) for p in pix}


def random_triangles(rng, kind, n):
    """Triangles in pixel space of one hard kind."""
    lo, hi = np.array([-3.0, -3.0]), np.array([W + 3.0, H + 3.0])
    t = rng.uniform(lo, hi, size=(n, 3, 2))
    if kind == "horizontal":          # an edge on a row of pixel centres, or between rows
        y = np.where(rng.random(n) < 0.5, np.floor(t[:, 0, 1]) + 0.5, t[:, 0, 1])
        t[:, 0, 1] = y
        t[:, 1, 1] = y
    elif kind == "vertical":          # an edge on a column of pixel centres
        x = np.floor(t[:, 0, 0]) + 0.5
        t[:, 0, 0] = x
        t[:, 1, 0] = x
    elif kind == "one_pixel_spans":   # thinner than a pixel in x: spans of one sample
        x0 = np.floor(rng.uniform(0, W, n)) + rng.uniform(0.3, 0.7, n)
        t[:, :, 0] = x0[:, None] + rng.uniform(-0.3, 0.3, size=(n, 3))
    elif kind == "sliver":            # long and thin, any direction
        a = rng.uniform([0, 0], [W, H], size=(n, 2))
        d = rng.normal(size=(n, 2)) * 10
        perp = np.stack([-d[:, 1], d[:, 0]], 1) / np.linalg.norm(d, axis=1, keepdims=True)
        t = np.stack([a, a + d, a + rng.uniform(0, 1, (n, 1)) * d + perp * rng.uniform(0.02, 0.8, (n, 1))], axis=1)
    elif kind == "huge":              # larger than the image
        t = rng.uniform(-200.0, 200.0, size=(n, 3, 2))
    elif kind == "on_centres":        # every vertex on a pixel centre: many exact ties
        t = np.floor(t) + 0.5
    elif kind == "on_corners":        # every vertex on a pixel corner
        t = np.round(t)
    elif kind == "tiny":              # smaller than a pixel
        t = t[:, :1] + rng.uniform(-0.6, 0.6, size=(n, 3, 2))
    return t


KINDS = ["general", "horizontal", "vertical", "one_pixel_spans", "sliver", "huge",
         "on_centres", "on_corners", "tiny"]


# ------------------------------------------------------------ uv_to_pixel

def test_uv_to_pixel_maps_texel_centres_to_half_integers():
    w, h = 8, 4
    i, j = np.meshgrid(np.arange(w), np.arange(h), indexing="ij")
    uv = np.stack([(i + 0.5) / w, (j + 0.5) / h], axis=-1)
    px = raster.uv_to_pixel(uv, w, h)
    assert px.dtype == np.float64 and px.shape == uv.shape
    np.testing.assert_array_equal(px[..., 0], i + 0.5)
    np.testing.assert_array_equal(px[..., 1], j + 0.5)   # v = 0 is row 0, the bottom row
    np.testing.assert_array_equal(raster.uv_to_pixel([[0.0, 0.0], [1.0, 1.0]], w, h), [[0, 0], [w, h]])


# --------------------------------------------------------- against oracle

@pytest.mark.parametrize("kind", KINDS)
def test_coverage_and_gouraud_values_equal_the_scanline_oracle(kind):
    rng = np.random.default_rng(KINDS.index(kind))
    tris = random_triangles(rng, kind, 25)
    values = rng.uniform(0.0, 1.0, size=(len(tris), 3, 4))       # four channels
    s = raster.subpixel_bits(tris, W, H)
    oracle = {(p, t): np.array(v) for p, t, v in scanline.scanline_gouraud(tris.tolist(), values.tolist(), W, H, s)}
    pix, tri, bc = fragments(tris, max_samples=int(rng.integers(1, 300)))
    fast = {}
    for p, t, b in zip(pix.tolist(), tri.tolist(), bc):
        assert (p, t) not in fast, "a triangle covered a pixel twice"
        fast[(p, t)] = b @ values[t]
    assert set(fast) == set(oracle)
    if kind != "tiny":
        assert len(oracle) > 20
    worst = max((np.abs(fast[k] - oracle[k]).max() for k in oracle), default=0.0)
    assert worst < TOL, worst


@pytest.mark.parametrize("kind", KINDS)
def test_phong_normals_equal_the_scanline_oracle(kind):
    rng = np.random.default_rng(100 + KINDS.index(kind))
    tris = random_triangles(rng, kind, 25)
    normals = rng.normal(size=(len(tris), 3, 3))
    normals /= np.linalg.norm(normals, axis=2, keepdims=True)
    normals[:, 2] = np.where(rng.random((len(tris), 1)) < 0.2, -normals[:, 0], normals[:, 2])  # opposed corners
    s = raster.subpixel_bits(tris, W, H)
    oracle = {(p, t): v for p, t, v in scanline.scanline_phong(tris.tolist(), normals.tolist(), W, H, s)}
    pix, tri, bc = fragments(tris)
    assert {(p, t) for p, t in zip(pix.tolist(), tri.tolist())} == set(oracle)
    worst = 0.0
    for p, t, b in zip(pix.tolist(), tri.tolist(), bc):
        n = b @ normals[t]
        length = np.linalg.norm(n)
        want = oracle[(p, t)]
        if length < 1e-3:     # renormalising a near-zero normal amplifies float32 rounding
            continue
        assert want is not None
        worst = max(worst, np.abs(n / length - np.array(want)).max())
    assert worst < TOL, worst


def test_phong_oracle_shades_positions_and_normals():
    tri = [[(1.0, 1.0), (9.0, 2.0), (3.0, 8.0)]]
    normals = [[(0, 0, 1), (1, 0, 1), (0, 1, 1)]]
    positions = [[(0, 0, 0), (2, 0, 0), (0, 2, 0)]]
    got = scanline.scanline_phong(tri, normals, 12, 12, 16, shade=lambda p, n: (p[0] + n[2],),
                                  positions=positions)
    assert len(got) > 10
    for _, _, (v,) in got:
        assert 0.5 < v < 3.0


def test_oracle_divisions_by_zero_are_handled():
    # A horizontal bottom edge on a row of centres, a horizontal top edge, an
    # apex exactly on a pixel centre (a one-point span), a zero-area triangle.
    tris = [[(2.5, 2.5), (10.5, 2.5), (6.5, 8.5)],
            [(2.5, 9.5), (10.5, 9.5), (6.5, 3.5)],
            [(3.0, 3.0), (3.0, 3.0), (8.0, 8.0)]]
    values = [[(0.0,), (1.0,), (2.0,)]] * 3
    got = scanline.scanline_gouraud(tris, values, 16, 16, 16)
    assert all(np.isfinite(v[0]) for _, _, v in got)
    assert {t for _, t, _ in got} == {0, 1}


# ----------------------------------------------------- coverage by hand

def test_one_triangle_covers_the_texels_computed_by_hand():
    # Vertices on pixel corners: no sample on an edge. Inside: x >= 1, y >= 1,
    # x + y <= 7 with x = i + 0.5, y = j + 0.5  ->  i, j >= 1 and i + j <= 5.
    tri = np.array([[[1.0, 1.0], [6.0, 1.0], [1.0, 6.0]]])
    want = {(1, 1), (2, 1), (3, 1), (4, 1), (1, 2), (2, 2), (3, 2), (1, 3), (2, 3), (1, 4)}
    assert covered_set(tri, 8, 8) == want
    assert covered_set(tri[:, ::-1], 8, 8) == want          # either winding


def test_top_left_rule_on_samples_exactly_on_edges():
    # Vertices on pixel centres. Samples on the bottom edge (y = 0.5) are out
    # (a bottom edge), on the left edge (x = 0.5) in (a left edge), on the
    # hypotenuse x + y = 5 out (a right edge).
    tri = np.array([[[0.5, 0.5], [4.5, 0.5], [0.5, 4.5]]])
    want = {(0, 1), (1, 1), (2, 1), (0, 2), (1, 2), (0, 3)}
    assert covered_set(tri, 8, 8) == want
    assert covered_set(tri[:, [0, 2, 1]], 8, 8) == want
    # The mirrored triangle: its top edge (y = 4.5, interior below) is in, its
    # right edge (x = 4.5) out, its hypotenuse (now a left edge) in.
    mirror = np.array([[[4.5, 4.5], [0.5, 4.5], [4.5, 0.5]]])
    assert covered_set(mirror, 8, 8) == {(i, j) for j in range(1, 5) for i in range(4) if i + j >= 4}


def test_two_triangles_sharing_an_edge_cover_each_texel_once():
    # A 10 x 10 square of pixel centres split along a diagonal through centres.
    a = [[0.5, 0.5], [10.5, 0.5], [0.5, 10.5]]
    b = [[10.5, 0.5], [10.5, 10.5], [0.5, 10.5]]
    pix, tri, _ = fragments(np.array([a, b]), 12, 12)
    assert len(pix) == len(set(pix.tolist()))                     # no double cover
    got = {(int(p) % 12, int(p) // 12) for p in pix}
    assert got == {(i, j) for i in range(0, 10) for j in range(1, 11)}   # no gap: the half-open square
    # The 10 samples on the diagonal x + y = 11 (i + j = 10, from the vertex
    # (0.5, 10.5) to (9.5, 1.5)) go to b, for which it is a left edge.
    on_diagonal = [int(t) for p, t in zip(pix, tri) if p % 12 + p // 12 == 10]
    assert on_diagonal == [1] * 10


def test_a_fan_around_a_pixel_centre_covers_it_once():
    c = np.array([6.5, 6.5])
    ang = np.linspace(0, 2 * np.pi, 8, endpoint=False) + 0.1
    ring = c + 4 * np.stack([np.cos(ang), np.sin(ang)], 1)
    tris = np.array([[c, ring[k], ring[(k + 1) % 8]] for k in range(8)])
    pix, _, _ = fragments(tris, 14, 14)
    assert np.bincount(pix, minlength=14 * 14).max() == 1
    assert (6 * 14 + 6) in set(pix.tolist())


def test_a_jittered_triangulated_grid_covers_the_image_exactly_once():
    # A watertight mesh over [0, W] x [0, H], random diagonals, jittered
    # interior vertices, some on pixel centres: every pixel exactly once.
    rng = np.random.default_rng(7)
    nx, ny = 9, 7
    gx, gy = np.meshgrid(np.linspace(0, W, nx + 1), np.linspace(0, H, ny + 1), indexing="ij")
    pts = np.stack([gx, gy], -1)
    inner = (slice(1, -1), slice(1, -1))
    pts[inner] += rng.uniform(-0.8, 0.8, size=pts[inner].shape)
    snap = rng.random(pts[inner].shape[:2]) < 0.3
    pts[inner] = np.where(snap[..., None], np.floor(pts[inner]) + 0.5, pts[inner])
    tris = []
    for i in range(nx):
        for j in range(ny):
            p00, p10, p01, p11 = pts[i, j], pts[i + 1, j], pts[i, j + 1], pts[i + 1, j + 1]
            if rng.random() < 0.5:
                tris += [[p00, p10, p11], [p00, p11, p01]]
            else:
                tris += [[p00, p10, p01], [p10, p11, p01][::-1 if rng.random() < 0.5 else 1]]
    tris = np.array(tris)
    cov = raster.coverage(tris, W, H)
    assert cov.overlap == 0 and cov.samples == W * H
    assert np.all(cov.owner >= 0)
    pix, _, bc = fragments(tris)
    assert np.array_equal(np.sort(pix), np.arange(W * H))
    assert bc.min() > -1e-6 and bc.max() < 1 + 1e-6
    np.testing.assert_allclose(bc.sum(axis=1), 1.0, atol=1e-6)


# ------------------------------------------------------------- overlap

def test_overlap_count_and_later_triangle_wins():
    first = [[1.0, 1.0], [9.0, 1.0], [1.0, 9.0]]
    second = [[3.0, 3.0], [11.0, 3.0], [3.0, 11.0]]
    tris = np.array([first, second])
    a, b = covered_set(tris[:1], 12, 12), covered_set(tris[1:], 12, 12)
    cov = raster.coverage(tris, 12, 12)
    assert cov.overlap == len(a & b) > 0
    assert cov.samples == len(a) + len(b)
    for i, j in a | b:
        assert cov.owner[j, i] == (1 if (i, j) in b else 0)
    assert np.count_nonzero(cov.owner >= 0) == len(a | b)


def test_overlap_inside_one_chunk_and_across_chunks():
    rng = np.random.default_rng(11)
    tris = rng.uniform(0, 16, size=(40, 3, 2))
    per_tri = [covered_set(tris[k:k + 1], 16, 16) for k in range(len(tris))]
    want_owner = np.full((16, 16), -1)
    seen = np.zeros((16, 16), int)
    for k, cells in enumerate(per_tri):
        for i, j in cells:
            want_owner[j, i] = k
            seen[j, i] += 1
    for order in ("index", "tiles"):
        for max_samples in (1, 7, 10_000):
            r = raster.Rasterizer(tris, 16, 16, order=order)
            cov = r.coverage(max_samples=max_samples)
            np.testing.assert_array_equal(cov.owner, want_owner)
            assert cov.overlap == np.count_nonzero(seen > 1)


def test_tile_order_covers_the_same_samples():
    rng = np.random.default_rng(12)
    tris = random_triangles(rng, "general", 60) * 3           # over a 69 x 51 image
    ref = fragments(tris, 3 * W, 3 * H)
    got = [(int(p), int(t)) for fr in raster.Rasterizer(tris, 3 * W, 3 * H, order="tiles").fragments(max_samples=64)
           for p, t in zip(fr.pixel, fr.tri)]
    assert sorted(got) == sorted(zip(ref[0].tolist(), ref[1].tolist()))
    assert got != list(zip(ref[0].tolist(), ref[1].tolist()))   # a different order
    with pytest.raises(ValueError):
        raster.Rasterizer(tris, W, H, order="random")


def test_candidates_of_cull_rasterized_without_their_own_cull_cover_what_all_do():
    # Triangles partly far outside the image, partly non-finite: cull keeps
    # those that can touch it, and their rasterizer with culled=True (no cull
    # of its own) gives the same fragments, triangle for triangle, as the
    # rasterizer of every triangle; the snap precision is the whole set's.
    rng = np.random.default_rng(13)
    tris = random_triangles(rng, "general", 80) * 3 - 10.0    # some beyond every edge of a 69 x 51 image
    tris[5, 1, 0] = np.nan
    tris[9, 2, 1] = np.inf
    tris[11] += 1e5                                           # far away: lowers the precision
    cand, s = raster.cull(tris, 3 * W, 3 * H)
    assert s == raster.subpixel_bits(tris, 3 * W, 3 * H) and 0 < len(cand) < len(tris)
    assert not np.isin([5, 9, 11], cand).any()
    ref = fragments(tris, 3 * W, 3 * H)
    part = raster.Rasterizer(tris[cand], 3 * W, 3 * H, bits=s, culled=True)
    got = [(int(p), int(cand[t])) for fr in part.fragments(max_samples=64) for p, t in zip(fr.pixel, fr.tri)]
    assert got == list(zip(ref[0].tolist(), ref[1].tolist()))


def test_cull_drops_the_triangles_that_hold_no_sample_centre_and_keeps_every_one_that_covers():
    # Triangles smaller than the sample spacing, half with a vertex exactly
    # on a sample centre or on the edge of a box around one: cull drops those
    # whose box holds no centre, and what it keeps covers what the lecture's
    # scanline oracle says all of them cover.
    rng = np.random.default_rng(17)
    tris = random_triangles(rng, "tiny", 400) * 0.5
    tris[::2, 0] = np.floor(tris[::2, 0]) + 0.5                   # a vertex on a centre
    tris[1::4, :, 0] = np.clip(tris[1::4, :, 0], None, np.floor(tris[1::4, :1, 0]) + 0.5)   # box ends on one
    # Fans around points a quarter of a snap step off sample centres: the
    # snap puts each apex on its centre, which one triangle of the fan then
    # covers, though the centre lies outside the boxes of some of them
    # before the snap.
    s = raster.subpixel_bits(tris, W, H)
    off = 2.0 ** -(s + 2)
    fans = []
    for k, (i, j) in enumerate(rng.integers([1, 1], [W - 1, H - 1], size=(12, 2))):
        apex = np.array([i + 0.5 + off * (1 - 2 * (k & 1)), j + 0.5 + off * (1 - (k & 2))])
        ang = rng.uniform(0, 2 * np.pi) + np.linspace(0, 2 * np.pi, 7)
        ring = apex + 0.3 * np.stack([np.cos(ang), np.sin(ang)], axis=1)
        fans += [[apex, ring[a], ring[a + 1]] for a in range(6)]
    tris = np.concatenate([tris, np.array(fans)])
    cand, s = raster.cull(tris, W, H)
    assert s == raster.subpixel_bits(tris, W, H)
    assert len(cand) < 0.8 * len(tris)
    oracle = {(p, t) for p, t, _ in scanline.scanline_gouraud(tris.tolist(), np.zeros((len(tris), 3, 1)).tolist(),
                                                           W, H, s)}
    assert len(oracle) > 20
    part = raster.Rasterizer(tris[cand], W, H, bits=s, culled=True)
    got = {(int(p), int(cand[t])) for fr in part.fragments(max_samples=64) for p, t in zip(fr.pixel, fr.tri)}
    assert got == oracle


def test_cull_drops_sub_sample_triangles_that_miss_their_one_centre_and_keeps_the_near_misses():
    # Sub-sample triangles each with one sample centre in its box: many miss
    # it (cull drops those), some pass at less than a snap step from it, on
    # either side (the snap may put it inside: kept). What cull keeps covers
    # what all of them cover, fragment for fragment.
    rng = np.random.default_rng(29)
    n = 3000
    centre = rng.integers([1, 1], [W - 1, H - 1], size=(n, 1, 2)) + 0.5
    tris = centre + rng.uniform(-0.45, 0.45, size=(n, 3, 2))
    s = raster.subpixel_bits(tris, W, H)
    step = 2.0 ** -s
    # A third: an edge moved to pass within a fraction of a snap step of the centre.
    for k in range(0, n, 3):
        a, b = tris[k, 0], tris[k, 1]
        d = (b - a) / np.linalg.norm(b - a)
        normal = np.array([-d[1], d[0]])
        gap = np.dot(centre[k, 0] - a, normal) - rng.uniform(-1.5, 1.5) * step
        tris[k, :2] += gap * normal
    cand, s2 = raster.cull(tris, W, H)
    assert s2 == s
    ref = fragments(tris)
    covering = set(ref[1].tolist())
    assert set(cand.tolist()) >= covering
    assert len(cand) < len(covering) + 0.2 * (n - len(covering))       # most of those that miss are dropped
    part = raster.Rasterizer(tris[cand], W, H, bits=s, culled=True)
    got = [(int(p), int(cand[t])) for fr in part.fragments(max_samples=64) for p, t in zip(fr.pixel, fr.tri)]
    assert sorted(got) == sorted(zip(ref[0].tolist(), ref[1].tolist()))


# --------------------------------------------------- chunks, bands, order

def test_chunks_and_row_bands_give_the_same_fragments():
    rng = np.random.default_rng(5)
    tris = np.concatenate([random_triangles(rng, "general", 20), random_triangles(rng, "huge", 3)])
    ref = fragments(tris)
    for max_samples in (1, 13, 500, 1 << 20):
        got = fragments(tris, max_samples=max_samples)
        np.testing.assert_array_equal(got[0], ref[0])
        np.testing.assert_array_equal(got[1], ref[1])
        np.testing.assert_allclose(got[2], ref[2], atol=1e-6)
    r = raster.Rasterizer(tris, W, H)
    banded = [fr for r0 in range(0, H, 4) for fr in r.fragments(rows=(r0, min(r0 + 4, H)))]
    pairs = sorted((int(p), int(t)) for fr in banded for p, t in zip(fr.pixel, fr.tri))
    assert pairs == sorted(zip(ref[0].tolist(), ref[1].tolist()))
    # Ascending triangle order within the stream.
    assert np.all(np.diff(ref[1]) >= 0)


def test_spans_describe_the_fragments():
    rng = np.random.default_rng(9)
    tris = np.concatenate([random_triangles(rng, "general", 15), random_triangles(rng, "one_pixel_spans", 5)])
    r = raster.Rasterizer(tris, W, H)
    pix, tri, bc = fragments(tris)
    got = {}
    kinds = set()
    for sp in r.spans(barycentrics=True):
        assert np.all(sp.length >= 1)
        kinds.add(sp.vertical)
        for k in range(len(sp.tri)):
            for d in range(sp.length[k]):
                i, j = (sp.i0[k], sp.j0[k] + d) if sp.vertical else (sp.i0[k] + d, sp.j0[k])
                assert sp.first_pixel(W)[k] + d * sp.stride(W) == j * W + i
                got[(int(j * W + i), int(sp.tri[k]))] = sp.bc0[k] + d * sp.dbc[k]
    assert kinds == {False, True}          # tall triangles run along columns
    assert set(got) == set(zip(pix.tolist(), tri.tolist()))
    for p, t, b in zip(pix.tolist(), tri.tolist(), bc):
        np.testing.assert_allclose(got[(p, t)], b, atol=1e-6)
    planes = r.barycentric_planes()
    i, j = pix % W, pix // W
    from_planes = planes[tri, 0] * i[:, None] + planes[tri, 1] * j[:, None] + planes[tri, 2]
    np.testing.assert_allclose(from_planes, bc, atol=1e-6)


@pytest.mark.parametrize("piece", [1, 3, raster.PIECE])
def test_sample_rows_lay_out_every_sample_of_the_runs_once(piece):
    # Huge triangles give runs longer than a piece (cut into several pieces).
    rng = np.random.default_rng(21)
    tris = np.concatenate([random_triangles(rng, "general", 12), random_triangles(rng, "huge", 2),
                           random_triangles(rng, "one_pixel_spans", 4)])
    r = raster.Rasterizer(tris, W, H)
    kinds = set()
    for sp in r.spans():
        kinds.add(sp.vertical)
        sr = sp.rows(W, piece)
        # Written out per run: (run, offset) -> pixel.
        want = {(k, d): int(sp.first_pixel(W)[k] + d * sp.stride(W))
                for k in range(len(sp.tri)) for d in range(int(sp.length[k]))}
        run = sr.spread(sr.span)
        off = sr.spread(sr.along) + sr.offsets_along()
        got = {(int(k), int(d)): int(p) for k, d, p in zip(run, off, sr.pixel)}
        assert sr.k == len(sr.pixel) == len(got) == len(want) == sp.n_samples
        assert got == want
        assert np.all((sr.length >= 1) & (sr.length <= piece))
        assert np.all(np.diff(sr.length) <= 0)                      # longest first
        assert sr.counts == [int(np.count_nonzero(sr.length > t)) for t in range(len(sr.counts))]
        np.testing.assert_array_equal(sr.spread(sr.tri), sp.tri[run])
        # A piece starts at its run's first pixel plus its offset.
        np.testing.assert_array_equal(sr.j0 * W + sr.i0, sp.first_pixel(W)[sr.span] + sr.along * sp.stride(W))
        # expand: start + d * step, per piece, for two channels.
        start = rng.normal(size=(2, len(sr.span))).astype(np.float32)
        step = rng.normal(size=(2, len(sr.span))).astype(np.float32)
        values = sr.expand(start, step, np.empty((2, sr.k), np.float32))
        d = sr.offsets_along()
        piece_of = sr.spread(np.arange(len(sr.span)))
        exact = start.astype(np.float64)[:, piece_of] + d * step.astype(np.float64)[:, piece_of]
        np.testing.assert_allclose(values, exact, rtol=0, atol=1e-5 * max(piece, 1))
    assert kinds == {False, True}


def test_barycentrics_interpolate_vertex_positions():
    # bc @ vertices gives back the sample position (of the snapped triangle).
    rng = np.random.default_rng(2)
    tris = random_triangles(rng, "general", 10)
    pix, tri, bc = fragments(tris)
    centres = np.stack([pix % W + 0.5, pix // W + 0.5], 1)
    back = np.einsum("kv,kvc->kc", bc, tris[tri])
    np.testing.assert_allclose(back, centres, atol=1e-3)    # float32 bc times coordinates up to ~30


# ------------------------------------------------------------ edge cases

def test_degenerate_and_non_finite_triangles_cover_nothing():
    tris = np.array([
        [[1, 1], [5, 5], [9, 9]],               # collinear
        [[2, 2], [2, 2], [2, 2]],               # a point
        [[np.nan, 1], [5, 5], [9, 1]],
        [[np.inf, 1], [5, 5], [9, 1]],
        [[-50, -50], [-40, -50], [-45, -40]],   # outside the image
    ], dtype=float)
    pix, _, _ = fragments(tris)
    assert len(pix) == 0
    assert raster.coverage(tris, W, H).samples == 0


def test_far_coordinates_lower_the_subpixel_precision_or_fail_clearly():
    near = np.array([[[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]]])
    assert raster.subpixel_bits(near, 16, 16) == raster.MAX_SUBPIXEL_BITS
    far = np.array([[[0.0, 0.0], [3e5, 0.0], [0.0, 10.0]]])
    assert 1 <= raster.subpixel_bits(far, 16, 16) < raster.MAX_SUBPIXEL_BITS
    assert len(fragments(far, 16, 16)[0]) > 0
    absurd = np.array([[[0.0, 0.0], [1e12, 0.0], [0.0, 10.0]]])
    with pytest.raises(ValueError, match="too far"):
        raster.Rasterizer(absurd, 16, 16)
    # Far-away triangles that cannot touch the image do not count.
    elsewhere = np.concatenate([near, [[[1e12, 1e12], [1e12 + 1, 1e12], [1e12, 1e12 + 1]]]])
    assert raster.subpixel_bits(elsewhere, 16, 16) == raster.MAX_SUBPIXEL_BITS


def test_bad_image_size_is_an_error():
    with pytest.raises(ValueError):
        raster.Rasterizer(np.zeros((0, 3, 2)), 0, 5)
    assert list(raster.rasterize(np.zeros((0, 3, 2)), 4, 4)) == []

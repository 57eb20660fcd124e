"""The ray engine (lib_shading.bvh, lib_shading.trace) against independent truth:
a float64 brute force over every triangle, the exact shadow of a sphere, a
closed box that must not leak, and surfaces that must not shadow themselves."""

import numpy as np
import pytest

from lib_shading import bvh as bvh_mod
from lib_shading import trace


def brute_force(tri, o, d):
    """Closest hit by Möller-Trumbore in float64 over every triangle: ``(t, tri, u, v)``."""
    v0, v1, v2 = tri[:, 0], tri[:, 1], tri[:, 2]
    e1, e2 = v1 - v0, v2 - v0
    pv = np.cross(d[:, None], e2[None])
    det = (e1[None] * pv).sum(-1)
    with np.errstate(all="ignore"):
        tv = o[:, None] - v0[None]
        u = (tv * pv).sum(-1) / det
        qv = np.cross(tv, e1[None])
        v = (d[:, None] * qv).sum(-1) / det
        t = (e2[None] * qv).sum(-1) / det
    ok = (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0) & (det != 0)
    tt = np.where(ok, t, np.inf)
    best = tt.argmin(1)
    rows = np.arange(len(o))
    bt = tt[rows, best]
    return bt, np.where(np.isfinite(bt), best, -1), u[rows, best], v[rows, best]


def random_scene(rng, n=1500, floor=True):
    c = rng.random((n, 3)) * 10
    tri = c[:, None, :] + rng.normal(size=(n, 3, 3)) * 0.4
    if floor:
        f = np.array([[[-20, -20, 0], [20, -20, 0], [20, 20, 0]], [[-20, -20, 0], [20, 20, 0], [-20, 20, 0]]], float)
        tri = np.concatenate([tri, f])
    return tri


def uv_sphere(center, r, seg=96, rings=48):
    """Triangles ``(t, 3, 3)`` of a UV sphere (vertices on the sphere: it is inscribed)."""
    th = np.linspace(0, np.pi, rings + 1)
    ph = np.linspace(0, 2 * np.pi, seg + 1)
    P = np.stack([np.sin(th)[:, None] * np.cos(ph), np.sin(th)[:, None] * np.sin(ph),
                  np.cos(th)[:, None] * np.ones_like(ph)], -1) * r + center
    a, b = P[:-1, :-1], P[1:, :-1]
    c, d = P[1:, 1:], P[:-1, 1:]
    t1 = np.stack([a, b, c], -2).reshape(-1, 3, 3)
    t2 = np.stack([a, c, d], -2).reshape(-1, 3, 3)
    tri = np.concatenate([t1, t2])
    area = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    return tri[area > 1e-12 * r * r]


def box(lo, hi, rotation=None, center=None):
    """The 12 triangles of a closed box, optionally rotated about ``center``."""
    x = np.array([[lo[0], lo[1], lo[2]], [hi[0], lo[1], lo[2]], [hi[0], hi[1], lo[2]], [lo[0], hi[1], lo[2]],
                  [lo[0], lo[1], hi[2]], [hi[0], lo[1], hi[2]], [hi[0], hi[1], hi[2]], [lo[0], hi[1], hi[2]]], float)
    f = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                  [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]])
    if rotation is not None:
        x = (x - center) @ rotation.T + center
    return x[f], x


def shadow_rays(b, points, normals, light):
    """Offset shadow rays from ``points`` (world) to a point ``light``: ``(o, d)``, t_max 1."""
    p = trace.to_local(b, points)
    ll = trace.to_local(b, np.asarray(light)[None])[0]
    n = np.asarray(normals, dtype=np.float32)
    n = np.where(((n * (ll - p)).sum(1) < 0)[:, None], -n, n)
    o = trace.offset_ray_origin(p, n)
    return o, (ll - o).astype(np.float32)


def test_closest_and_any_hit_agree_with_brute_force():
    rng = np.random.default_rng(1)
    tri = random_scene(rng)
    b = bvh_mod.build(tri)
    R = 3000
    o = rng.random((R, 3)) * 12 - 1
    d = rng.normal(size=(R, 3)).astype(np.float32)
    ol = trace.to_local(b, o)
    h = trace.intersect(b, ol, d)
    occ = trace.intersect_p(b, ol, d, np.float32(2.0))
    bt, bi, u, v = brute_force(tri - b.origin, ol.astype(np.float64), d.astype(np.float64))
    clear = np.abs(bt - 2.0) > 1e-3                 # not within rounding of t_max
    assert np.mean(bi == h.tri) >= 0.999
    assert np.mean(((bt < 2.0) == occ)[clear]) == 1.0
    same = (bi == h.tri) & (bi >= 0)
    assert same.sum() > 500
    np.testing.assert_allclose(h.t[same], bt[same], rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(h.b1[same], u[same], atol=1e-4)
    np.testing.assert_allclose(h.b2[same], v[same], atol=1e-4)
    assert np.all(np.isinf(h.t[h.tri < 0]))


def test_build_layout_is_a_tree_over_every_reference():
    rng = np.random.default_rng(2)
    tri = random_scene(rng, 5000)
    b = bvh_mod.build(tri)
    kids = b.children.ravel()
    leaves = np.sort(~kids[kids < 0])
    inner = np.sort(kids[kids >= 0])
    np.testing.assert_array_equal(leaves, np.arange(b.leaf_start.size - 1))   # each leaf once
    np.testing.assert_array_equal(inner, np.arange(1, b.children.shape[0]))   # each node once, root 0
    sizes = np.diff(b.leaf_start)
    assert sizes.min() >= 1 and sizes.max() <= bvh_mod.LEAF_SIZE
    # Every triangle is referenced, the floor's two by many tight pieces.
    assert set(np.unique(b.ref_tri)) == set(range(len(tri)))
    assert np.sum(b.ref_tri >= 5000) > 100
    # Every leaf's box (at its parent) holds its triangles.
    for node in range(b.children.shape[0]):
        for c in range(2):
            k = b.children[node, c]
            if k < 0:
                refs = b.ref_tri[b.leaf_start[~k]:b.leaf_start[~k + 1]]
                v = b.tri[refs].reshape(-1, 3)
                lo, hi = b.child_boxes[node, 6 * c:6 * c + 3], b.child_boxes[node, 6 * c + 3:6 * c + 6]
                # A split reference's box holds its piece, not the whole triangle:
                # check the triangle's piece overlaps (box intersects triangle box).
                assert np.all(lo <= v.max(0) + 1e-6) and np.all(hi >= v.min(0) - 1e-6)
    assert b.bytes_per_triangle() <= 128


def test_degenerate_inputs():
    b = bvh_mod.build(np.zeros((0, 3, 3)))
    assert not trace.intersect_p(b, np.zeros((4, 3)), np.ones((4, 3)), np.inf).any()
    assert trace.intersect(b, np.zeros((4, 3)), np.ones((4, 3))).tri.tolist() == [-1] * 4
    one = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]]], float)
    b = bvh_mod.build(one)
    o = trace.to_local(b, [[0.25, 0.25, 1.0], [0.75, 0.75, 1.0], [0.25, 0.25, 1.0]])
    d = np.array([[0, 0, -1], [0, 0, -1], [0, 0, 0]], np.float32)   # the last: no direction
    h = trace.intersect(b, o, d)
    assert h.tri.tolist() == [0, -1, -1]
    assert h.t[0] == pytest.approx(1.0) and h.b1[0] == pytest.approx(0.25) and h.b2[0] == pytest.approx(0.25)
    assert trace.intersect_p(b, o, d, np.float32(0.999)).tolist() == [False, False, False]
    assert trace.intersect_p(b, o, d, np.float32(1.001)).tolist() == [True, False, False]
    # A degenerate (zero-area) triangle is never hit.
    b = bvh_mod.build(np.array([[[0, 0, 0], [1, 0, 0], [2, 0, 0]]], float))
    assert not trace.intersect_p(b, trace.to_local(b, [[1, 0, 1]]), [[0, 0, -1]], np.inf).any()


def test_sphere_shadow_on_plane_is_the_exact_projection():
    """A point light above a sphere above a plane: the plane's texels inside
    the sphere's exact shadow (the segment to the light meets the sphere) are
    shadowed and those outside are lit, except within one texel of the edge."""
    c, r = np.array([0.3, -0.2, 1.0]), 0.5
    light = np.array([0.8, 0.4, 3.0])
    n = 256
    size = 4.0
    h = size / n
    g = (np.arange(n) + 0.5) * h - size / 2
    X, Y = np.meshgrid(g, g, indexing="ij")
    plane = np.array([[[-3, -3, 0], [3, -3, 0], [3, 3, 0]], [[-3, -3, 0], [3, 3, 0], [-3, 3, 0]]], float)
    tri = np.concatenate([uv_sphere(c, r, 192, 96), plane])
    b = bvh_mod.build(tri)

    def exact(px, py):
        p = np.stack([px, py, np.zeros_like(px)], -1).reshape(-1, 3)
        d = light - p
        L = np.linalg.norm(d, axis=1)
        d = d / L[:, None]
        s = ((c - p) * d).sum(1)
        dist2 = ((c - p) ** 2).sum(1) - s * s
        return ((dist2 < r * r) & (s > 0) & (s < L)).reshape(px.shape)

    inside = exact(X, Y)
    settled = np.ones_like(inside)
    for ang in np.linspace(0, 2 * np.pi, 16, endpoint=False):
        settled &= exact(X + h * np.cos(ang), Y + h * np.sin(ang)) == inside
    pts = np.stack([X, Y, np.zeros_like(X)], -1).reshape(-1, 3)
    o, d = shadow_rays(b, pts, np.tile([0, 0, 1.0], (len(pts), 1)), light)
    occ = trace.intersect_p(b, o, d, np.float32(1.0)).reshape(n, n)
    assert inside.sum() > 2000 and (settled & ~inside).sum() > 20000
    np.testing.assert_array_equal(occ[settled], inside[settled])


@pytest.mark.parametrize("far", [False, True])
def test_no_leak_out_of_a_closed_box(far):
    """A light inside a closed (rotated) box: every point outside is shadowed,
    rays aimed exactly at the box's edges and vertices included."""
    rng = np.random.default_rng(3)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    center = np.array([1000.0, -2000.0, 500.0]) if far else np.array([0.1, 0.2, 0.3])
    tri, corners = box(center - [1.0, 0.7, 0.5], center + [1.0, 0.7, 0.5], q, center)
    light = center + [0.11, -0.07, 0.05]
    b = bvh_mod.build(tri, origin=np.zeros(3) if far else None)
    edges = [(0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (5, 6), (6, 7), (7, 4), (0, 4), (1, 5), (2, 6), (3, 7),
             (0, 2), (0, 5), (1, 6), (2, 7), (3, 4), (4, 6)]          # box edges and face diagonals
    s = np.linspace(0, 1, 257)
    targets = np.concatenate([corners] + [corners[i] + s[:, None] * (corners[j] - corners[i]) for i, j in edges])
    scale = rng.uniform(1.5, 4.0, len(targets))
    outside = light + scale[:, None] * (targets - light)
    o = trace.to_local(b, outside)
    d = (trace.to_local(b, light[None])[0] - o).astype(np.float32)
    occ = trace.intersect_p(b, o, d, np.float32(1.0))
    assert occ.all(), f"{(~occ).sum()} of {occ.size} rays leaked"
    hits = trace.intersect(b, o, d)
    assert (hits.tri >= 0).all()


@pytest.mark.parametrize("far", [False, True])
def test_no_acne_at_grazing_angles(far):
    """A plane and a sphere lit from 1 to 89 degrees above the tangent plane:
    no point whose surface faces the light is shadowed by its own surface."""
    rng = np.random.default_rng(4)
    offset = np.array([4096.5, -1024.25, 333.0]) if far else np.zeros(3)
    plane = np.array([[[-50, -50, 0], [50, -50, 0], [50, 50, 0]], [[-50, -50, 0], [50, 50, 0], [-50, 50, 0]]], float)
    sphere = uv_sphere(np.zeros(3), 3.0, 48, 24)
    for tri in (plane + offset, sphere + offset):
        b = bvh_mod.build(tri, origin=np.zeros(3) if far else None)
        k = rng.integers(0, len(tri), 4000)
        uv = rng.random((4000, 2))
        uv = np.where(uv.sum(1, keepdims=True) > 1, 1 - uv, uv)
        T = tri[k]
        p = T[:, 0] + uv[:, :1] * (T[:, 1] - T[:, 0]) + uv[:, 1:] * (T[:, 2] - T[:, 0])
        ng = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
        ng /= np.linalg.norm(ng, axis=1, keepdims=True)
        if len(tri) == 2:                                              # the plane
            ng *= np.sign(ng[:, 2:3])
        else:
            ng *= np.sign((ng * (p - offset)).sum(1, keepdims=True))   # outward
        # A tangent direction per point, then the light at elevation a over it.
        t = np.cross(ng, rng.normal(size=ng.shape))
        t /= np.linalg.norm(t, axis=1, keepdims=True)
        for deg in (1, 2, 5, 10, 30, 60, 89):
            a = np.radians(deg)
            L = np.cos(a) * t + np.sin(a) * ng
            sun_o, sun_d = trace.offset_ray_origin(trace.to_local(b, p), ng), L.astype(np.float32)
            occ = trace.intersect_p(b, sun_o, sun_d, np.inf)
            assert not occ.any(), f"{occ.sum()} self-shadowed at {deg} degrees"


def test_threads_and_blocks_do_not_change_answers(monkeypatch):
    rng = np.random.default_rng(5)
    tri = random_scene(rng, 800)
    b = bvh_mod.build(tri)
    o = trace.to_local(b, rng.random((5000, 3)) * 12 - 1)
    d = rng.normal(size=(5000, 3)).astype(np.float32)
    one = trace.intersect(b, o, d)
    monkeypatch.setattr(trace, "BLOCK_RAYS", 700)
    two = trace.intersect(b, o, d, threads=2)
    np.testing.assert_array_equal(one.t, two.t)
    np.testing.assert_array_equal(one.tri, two.tri)
    np.testing.assert_array_equal(trace.intersect_p(b, o, d, 3.0), trace.intersect_p(b, o, d, 3.0, threads=2))


def test_axis_parallel_rays_from_box_planes():
    """Rays with zero direction components whose origins lie on the planes of
    the boxes (a grid's vertices under a light straight above): no occluder is
    missed."""
    g = np.linspace(-2, 2, 49)
    X, Y = np.meshgrid(g, g)
    cells = []
    for i in range(48):
        for j in range(48):
            a, b = [g[i], g[j], 0], [g[i + 1], g[j], 0]
            c, d = [g[i + 1], g[j + 1], 0], [g[i], g[j + 1], 0]
            cells += [[a, b, c], [a, c, d]]
    cube, _ = box(np.array([-0.4, -0.4, 0.6]), np.array([0.4, 0.4, 1.4]))
    tri = np.concatenate([np.array(cells), cube])
    b = bvh_mod.build(tri)
    pts = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], 1)
    o, d = shadow_rays(b, pts, np.tile([0, 0, 1.0], (len(pts), 1)), np.array([0, 0, 3.0]))
    occ = trace.intersect_p(b, o, d, np.float32(1.0))
    m = np.max(np.abs(pts[:, :2]), axis=1)
    half = 0.4 * 3 / 1.6
    assert occ[m < half - 0.02].all() and not occ[m > half + 0.02].any()

"""The UV cases of the corpus, in Blender, through the texture
target (``bpy.ops.shading_lab.shade(target="TEXTURE")``, image
``ShadingLab <object>``).

Each case builds its mesh and UV map by script and asserts: no crash; no NaN
or Inf in the image; nothing of the user's data changed (the snapshot of
test_corpus_blender.py, taken before and compared after); and either the
result checked against an independent computation made here, or a clear
error or warning checked by its text.

The independent computation (``Truth``): the texel centres
``((i + 0.5) / N, (j + 0.5) / N)`` tested against every UV triangle of
Blender's own ``loop_triangles`` and UV map in float64 (no lib_shading code),
the last containing triangle in ``loop_triangles`` order, its UV
barycentrics, and the model evaluated by ``reference.evaluate`` at the
interpolated world position and renormalised world normal (PHONG). The UVs
of every case are chosen so that no texel centre lies within 2e-4 texel of a
UV edge (asserted), where the top-left rule and the rasteriser's snapping to
2**-16 texel could decide either way; the cases that are about centres on
edges (zero-area faces) say so.
"""

import math

import numpy as np
import pytest

import bpy
from mathutils import Vector

import reference
from conftest import image_pixels
from test_corpus_blender import assert_unchanged, lit_scene, shade_fails, shade_ok, snapshot

TOL = 1e-4
EDGE_CLEARANCE = 2e-4  # texels


# --------------------------------------------------------------------------- building meshes

def grid_mesh(name, nx, ny, uv_of_face, size=2.0, bump=0.3):
    """An ``nx`` x ``ny`` grid of quads in the xy plane with a smooth bump in
    z, shaded smooth; ``uv_of_face(k, ix, iy)`` gives the four UVs of quad
    ``k`` (corners in the order (ix, iy), (ix+1, iy), (ix+1, iy+1), (ix, iy+1))."""
    verts = []
    for iy in range(ny + 1):
        for ix in range(nx + 1):
            x, y = (ix / nx - 0.5) * size, (iy / ny - 0.5) * size
            verts.append((x, y, bump * math.cos(1.3 * x) * math.cos(1.1 * y)))
    faces, uvs = [], []
    for iy in range(ny):
        for ix in range(nx):
            a = iy * (nx + 1) + ix
            faces.append((a, a + 1, a + nx + 2, a + nx + 1))
            uvs.extend(uv_of_face(len(faces) - 1, ix, iy))
    me = bpy.data.meshes.new(name)
    me.from_pydata(verts, [], faces)
    for p in me.polygons:
        p.use_smooth = True
    layer = me.uv_layers.new(name="UVMap")
    layer.uv.foreach_set("vector", np.asarray(uvs, dtype=np.float32).ravel())
    me.update()
    ob = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(ob)
    ob.location = (0.1, -0.2, 0.05)
    ob.rotation_euler = (0.3, -0.2, 0.4)
    return lit_scene(ob)


def rect(u0, v0, u1, v1):
    return [(u0, v0), (u1, v0), (u1, v1), (u0, v1)]


def image_of(obj):
    px = image_pixels(f"ShadingLab {obj.name}")
    assert px.shape[0] == px.shape[1]
    assert np.all(np.isfinite(px)), "NaN or Inf in the image"
    return px


def bake(obj, resolution, margin=0, **kw):
    """Shade ``obj`` into its texture (PHONG); returns (pixels, warnings)."""
    warnings = shade_ok(mode="PHONG", target="TEXTURE", resolution=resolution, margin=margin,
                        object_name=obj.name, **kw)
    return image_of(obj), warnings


# --------------------------------------------------------------------------- the independent computation

class Truth:
    """Texel coverage and values of ``obj`` at ``n`` x ``n``, computed here."""

    def __init__(self, obj, n, check_edges=True):
        me = obj.data
        me.calc_loop_triangles()
        uv = np.empty(len(me.loops) * 2, np.float32)
        me.uv_layers.active.uv.foreach_get("vector", uv)
        self.uv = uv.reshape(-1, 2).astype(np.float64)
        self.tris = np.array([t.loops[:] for t in me.loop_triangles], dtype=np.int64).reshape(-1, 3)
        self.obj, self.n = obj, n
        c = (np.arange(n) + 0.5) / n
        uu, vv = np.meshgrid(c, c)                       # [j, i]: row j (v), column i (u)
        p = np.stack([uu.ravel(), vv.ravel()], axis=1)   # texel (i, j) at p[j * n + i]
        t = self.uv[self.tris] * n                       # (t, 3, 2) in texels
        q = p * n
        # Edge functions e_k(p) = cross(b - a, p - a) for the edges opposite each vertex.
        e = []
        for k in range(3):
            a, b = t[:, (k + 1) % 3], t[:, (k + 2) % 3]
            d = b - a
            e.append(d[None, :, 0] * (q[:, None, 1] - a[None, :, 1]) - d[None, :, 1] * (q[:, None, 0] - a[None, :, 0]))
            if check_edges:
                length = np.hypot(d[:, 0], d[:, 1])
                area = self.areas(t)
                ok = (length > 0) & (np.abs(area) > 1e-9)
                dist = np.abs(e[-1][:, ok]) / length[ok]
                assert dist.size == 0 or dist.min() > EDGE_CLEARANCE, \
                    f"a texel centre lies {dist.min():.2e} texel from a UV edge: choose other UVs"
        e = np.stack(e, axis=2)                          # (texels, t, 3)
        area = self.areas(t)                             # twice the signed area
        sign = np.sign(area)
        inside = np.all(e * sign[None, :, None] > 0, axis=2) & (np.abs(area) > 1e-9)[None, :]
        self.count = inside.sum(axis=1).reshape(n, n)    # [j, i]: triangles containing the centre
        last = np.where(inside.any(axis=1), inside.shape[1] - 1 - np.argmax(inside[:, ::-1], axis=1), -1)
        self.last = last.reshape(n, n)
        with np.errstate(divide="ignore", invalid="ignore"):
            self.bary = (e / area[None, :, None]).reshape(n, n, -1, 3)

    @staticmethod
    def areas(t):
        return ((t[:, 1, 0] - t[:, 0, 0]) * (t[:, 2, 1] - t[:, 0, 1])
                - (t[:, 1, 1] - t[:, 0, 1]) * (t[:, 2, 0] - t[:, 0, 0]))

    @property
    def covered(self):
        return self.count > 0

    @property
    def overlapping(self):
        return int(np.count_nonzero(self.count > 1))

    def value(self, j, i):
        """The model (reference.evaluate) at texel (i, j), PHONG, on the last
        triangle that contains its centre."""
        t = self.last[j, i]
        assert t >= 0
        w = self.bary[j, i, t]
        me, ob = self.obj.data, self.obj
        scene = bpy.context.scene
        dg = bpy.context.evaluated_depsgraph_get()
        mw = ob.matrix_world
        nmat = mw.to_3x3().inverted().transposed()
        loops = self.tris[t]
        p = sum((me.vertices[me.loops[li].vertex_index].co * float(wk) for li, wk in zip(loops, w)), Vector())
        nrm = sum((me.corner_normals[li].vector * float(wk) for li, wk in zip(loops, w)), Vector())
        return np.array(reference.evaluate(mw @ p, (nmat @ nrm).normalized(), reference.lights_of(scene, dg),
                                           reference.viewer_of(scene, dg), scene.shading_lab))


def check_values(px, truth, samples=250, seed=7):
    """Covered texels (a random sample of them) equal the independent PHONG evaluation."""
    covered = np.argwhere(truth.covered)
    rng = np.random.default_rng(seed)
    pick = covered[rng.choice(len(covered), size=min(samples, len(covered)), replace=False)]
    err = max(np.abs(px[j, i, :3] - truth.value(j, i)).max() for j, i in pick)
    assert err < TOL, err
    return pick


def check_coverage(px, truth):
    """With margin 0: alpha is 1 exactly on the covered texels, 0 elsewhere, and uncovered texels are black."""
    alpha = px[..., 3]
    assert set(np.unique(alpha)) <= {0.0, 1.0}
    np.testing.assert_array_equal(alpha == 1.0, truth.covered)
    assert np.all(px[~truth.covered] == 0.0)


# --------------------------------------------------------------------------- the cases

def test_no_uv_map_names_the_fix(empty_scene):
    ob = grid_mesh("NoUV", 2, 2, lambda k, ix, iy: rect(0.1, 0.1, 0.4, 0.4))
    ob.data.uv_layers.remove(ob.data.uv_layers[0])
    before = snapshot()
    msg = shade_fails(r"mesh 'NoUV' has no UV map: add one \(UV > Smart UV Project, or UV > Unwrap\)",
                      mode="PHONG", target="TEXTURE", resolution=16)
    assert "UV > Smart UV Project" in msg
    assert_unchanged(before)
    assert "ShadingLab NoUV" not in bpy.data.images


def test_overlapping_uvs_warn_with_the_count(empty_scene, capfd):
    """Four quads; the UV rectangles of quads 1 and 2 overlap quad 0's, and
    quad 3 lies inside quad 2's: 3 overlaps, one of them triple."""
    islands = [rect(0.0731, 0.0613, 0.5417, 0.4829), rect(0.3119, 0.2537, 0.8843, 0.7121),
               rect(0.4021, 0.0391, 0.9613, 0.3473), rect(0.6271, 0.2917, 0.8117, 0.5183)]
    n = 64
    ob = grid_mesh("Overlap", 2, 2, lambda k, ix, iy: islands[k])
    truth = Truth(ob, n)
    want = truth.overlapping
    assert want > 200 and np.any(truth.count == 3)       # the case is what it says
    before = snapshot()
    capfd.readouterr()
    px, warnings = bake(ob, n)
    out = capfd.readouterr().out
    assert_unchanged(before)
    text = (f"{want} texels are covered by more than one UV triangle (overlapping UVs); "
            "the later triangle wins there")
    assert text in warnings                              # scene.shading_lab.last_warnings
    assert f"Warning: {text}" in out                     # the operator's report
    check_coverage(px, truth)
    # The later triangle (loop_triangles order) wins: every overlapping texel checked.
    for j, i in np.argwhere(truth.count > 1):
        np.testing.assert_allclose(px[j, i, :3], truth.value(j, i), atol=TOL)
    check_values(px, truth, samples=150)
    # With the default margin too: finite, same warning.
    px, warnings = bake(ob, n, margin=16)
    assert text in warnings
    assert_unchanged(before)


def test_no_overlap_no_warning(empty_scene):
    """The control: the same four quads side by side warn of nothing."""
    islands = [rect(0.0731, 0.0613, 0.4417, 0.4829), rect(0.5119, 0.0537, 0.9143, 0.4721),
               rect(0.0621, 0.5391, 0.4613, 0.9473), rect(0.5271, 0.5317, 0.9117, 0.9383)]
    ob = grid_mesh("Apart", 2, 2, lambda k, ix, iy: islands[k])
    truth = Truth(ob, 64)
    assert truth.overlapping == 0
    px, warnings = bake(ob, 64)
    assert "overlapping" not in warnings
    check_coverage(px, truth)


def test_zero_area_uv_faces_cover_nothing(empty_scene):
    """Quads 0 and 3 are normal. Quad 1's UVs are all one point, exactly a
    texel centre; quad 2's lie on one line that runs through a row of texel
    centres (the hardest place for a coverage test). Neither covers a texel."""
    n = 32
    c = lambda k: (k + 0.5) / n                                   # noqa: E731
    islands = [rect(0.0731, 0.0613, 0.4417, 0.4829),
               [(c(20), c(5))] * 4,
               [(c(18), c(27)), (c(24), c(27)), (c(30), c(27)), (c(22), c(27))],
               rect(0.5271, 0.2317, 0.9117, 0.6383)]
    ob = grid_mesh("ZeroUV", 2, 2, lambda k, ix, iy: islands[k])
    truth = Truth(ob, n, check_edges=False)
    Truth(_only_faces(ob, [0, 3]), n)                              # the clearance holds for the real faces
    before = snapshot()
    px, warnings = bake(ob, n)
    assert_unchanged(before)
    assert "overlapping" not in warnings
    check_coverage(px, truth)
    assert px[5, 20, 3] == 0.0                                     # the point
    assert np.all(px[27, 18:31, 3] == 0.0)                         # the line
    check_values(px, truth, samples=100)
    # A mesh whose only face has zero UV area: nothing covered, a warning that says why.
    only = _only_faces(ob, [2], name="ZeroOnly")
    bpy.context.view_layer.objects.active = only
    before = snapshot()
    px, warnings = bake(only, n, margin=16)
    assert_unchanged(before)
    assert np.all(px == 0.0)
    assert "no texel centre lies inside a UV triangle: the UVs are degenerate or outside [0, 1]" in warnings


def _only_faces(ob, keep, name=None):
    """A copy of ``ob`` (same transform, same UVs) with only the faces ``keep``."""
    me = ob.data
    verts = [tuple(v.co) for v in me.vertices]
    faces = [tuple(me.polygons[k].vertices) for k in keep]
    uvs = [tuple(me.uv_layers[0].uv[li].vector) for k in keep for li in me.polygons[k].loop_indices]
    new = bpy.data.meshes.new(name or ob.name + "Part")
    new.from_pydata(verts, [], faces)
    for p in new.polygons:
        p.use_smooth = True
    new.uv_layers.new(name="UVMap").uv.foreach_set("vector", np.asarray(uvs, np.float32).ravel())
    obj = bpy.data.objects.new(new.name, new)
    bpy.context.scene.collection.objects.link(obj)
    obj.matrix_world = ob.matrix_world.copy()
    bpy.context.view_layer.update()
    return obj


def test_uvs_outside_unit_square(empty_scene):
    """Quad 0 straddles every side of [0, 1]^2, quad 1 lies partly out on
    the left, quad 2 entirely outside (u in [1.5, 2.5]: no wrapping), quad 3
    partly below. Only the part inside [0, 1]^2 is covered."""
    n = 48
    islands = [[(-0.3117, -0.2231), (1.2543, -0.1379), (1.3121, 1.4073), (-0.2269, 1.1537)],
               rect(-0.6213, 0.4117, 0.2371, 0.6929),
               rect(1.5123, 0.2237, 2.4719, 0.8121),
               rect(0.6337, -0.8419, 0.8813, 0.1271)]
    ob = grid_mesh("OutUV", 2, 2, lambda k, ix, iy: islands[k])
    truth = Truth(ob, n)
    assert truth.covered.all()                                    # quad 0 covers the whole square
    before = snapshot()
    px, warnings = bake(ob, n)
    assert_unchanged(before)
    check_coverage(px, truth)
    # Quads 1 and 3 overlap quad 0 where they are inside; quad 2 adds nothing.
    text = f"{truth.overlapping} texels are covered by more than one UV triangle"
    assert truth.overlapping > 0 and text in warnings
    check_values(px, truth, samples=200)
    # Without quad 0: the parts of quads 1 and 3 inside [0, 1]^2 only, nothing of quad 2.
    part = _only_faces(ob, [1, 2, 3])
    bpy.context.view_layer.objects.active = part
    truth = Truth(part, n)
    before = snapshot()
    px, warnings = bake(part, n)
    assert_unchanged(before)
    check_coverage(px, truth)
    assert 0 < truth.covered.sum() < n * n / 2
    assert "overlapping" not in warnings
    # Coverage by hand: quad 1 covers u < 0.2371, 0.4117 < v < 0.6929; quad 3 0.6337 < u < 0.8813, v < 0.1271.
    c = (np.arange(n) + 0.5) / n
    uu, vv = np.meshgrid(c, c)
    hand = ((uu < 0.2371) & (vv > 0.4117) & (vv < 0.6929)) | ((uu > 0.6337) & (uu < 0.8813) & (vv < 0.1271))
    np.testing.assert_array_equal(truth.covered, hand)
    check_values(px, truth, samples=150)


def test_uvs_far_outside_names_the_fix(empty_scene):
    ob = grid_mesh("FarUV", 1, 1, lambda k, ix, iy: [(0.1, 0.1), (3e9, 0.2), (0.9, 0.9), (0.1, 0.8)])
    before = snapshot()
    shade_fails(r"too far outside.*bring the UVs back near \[0, 1\]", mode="PHONG", target="TEXTURE",
                resolution=64)
    assert_unchanged(before)
    assert "ShadingLab FarUV" not in bpy.data.images


@pytest.mark.parametrize("margin", [0, 16])
def test_resolution_1_covered(empty_scene, margin):
    """One texel, whose centre (0.5, 0.5) lies inside the second triangle of
    the only quad: its value is the model at that surface point."""
    ob = grid_mesh("One", 1, 1, lambda k, ix, iy: [(0.1131, 0.0917), (0.9213, 0.1271), (0.8719, 0.9043),
                                                     (0.0837, 0.8123)])
    truth = Truth(ob, 1)
    assert truth.covered[0, 0]
    before = snapshot()
    px, warnings = bake(ob, 1, margin=margin)
    assert_unchanged(before)
    assert px.shape == (1, 1, 4) and px[0, 0, 3] == 1.0
    np.testing.assert_allclose(px[0, 0, :3], truth.value(0, 0), atol=TOL)
    assert px[0, 0, :3].max() > 0.05
    assert bpy.context.scene.shading_lab.last_pixels == 1


@pytest.mark.parametrize("margin", [0, 16])
def test_resolution_1_uncovered(empty_scene, margin):
    """The only quad's UVs miss the centre (0.5, 0.5): alpha 0 (the margin
    has no covered texel to copy from), and a warning says why."""
    ob = grid_mesh("OneMiss", 1, 1, lambda k, ix, iy: rect(0.0531, 0.0713, 0.4417, 0.4629))
    truth = Truth(ob, 1)
    assert not truth.covered[0, 0]
    before = snapshot()
    px, warnings = bake(ob, 1, margin=margin)
    assert_unchanged(before)
    assert px.shape == (1, 1, 4)
    np.testing.assert_array_equal(px, np.zeros((1, 1, 4), np.float32))
    assert "no texel centre lies inside a UV triangle" in warnings

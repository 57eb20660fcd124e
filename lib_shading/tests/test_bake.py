"""lib_shading.bake: the texture target (spec 6), bpy-free.

Conventions under test: the image is (N, N, 4) float32, rows bottom-up,
texel (i, j) has its centre at ((i + 0.5) / N, (j + 0.5) / N) in UV; covered
texels have alpha 1; the later UV triangle wins where UVs overlap; the margin
fills uncovered texels within ``margin`` texels (Euclidean, centre to centre)
from their nearest covered texel.
"""

import math
import tracemalloc

import numpy as np
import pytest

from lib_shading import bake, margin as margin_mod, pipelines, raster
from lib_shading.evaluation import scanline
from lib_shading.geometry import Mesh
from lib_shading.lighting import Light, Material, ShadeOptions, ShadingError, Viewer, shade_points
from lib_shading.tolerances import REORDERED_SUM_RTOL

TOL_PHONG = 1e-4     # float32 kernel against the float64 formula below
TOL_GOURAUD = 1e-5   # float32 interpolation of float32 corner colours


# ----------------------------------------------------------------- meshes

def uv_sphere(segments=24, rings=12, radius=1.0, matrix_world=None) -> Mesh:
    """A UV sphere with the usual lat-long UV map (seam and poles split in UV)
    and smooth corner normals (the unit position), as Blender would give."""
    pos = [(0.0, 0.0, radius)]
    for r in range(1, rings):
        th = math.pi * r / rings
        for s in range(segments):
            ph = 2 * math.pi * s / segments
            pos.append((radius * math.sin(th) * math.cos(ph), radius * math.sin(th) * math.sin(ph),
                        radius * math.cos(th)))
    pos.append((0.0, 0.0, -radius))
    pos = np.array(pos)
    bottom = len(pos) - 1

    def vid(r, s):           # ring r = 1 .. rings - 1
        return 1 + (r - 1) * segments + s % segments

    faces, uvs = [], []
    for s in range(segments):
        u0, u1 = s / segments, (s + 1) / segments
        faces.append([0, vid(1, s), vid(1, s + 1)])
        uvs += [((u0 + u1) / 2, 1.0), (u0, 1 - 1 / rings), (u1, 1 - 1 / rings)]
        for r in range(1, rings - 1):
            va, vb = 1 - r / rings, 1 - (r + 1) / rings
            faces.append([vid(r, s), vid(r + 1, s), vid(r + 1, s + 1), vid(r, s + 1)])
            uvs += [(u0, va), (u0, vb), (u1, vb), (u1, va)]
        faces.append([vid(rings - 1, s), bottom, vid(rings - 1, s + 1)])
        uvs += [(u0, 1 / rings), ((u0 + u1) / 2, 0.0), (u1, 1 / rings)]
    kwargs = {} if matrix_world is None else {"matrix_world": matrix_world}
    mesh = Mesh.from_faces(pos, faces, uv=np.array(uvs), **kwargs)
    mesh.corner_normals = pos[mesh.corner_verts] / radius
    return mesh


def two_faces(uv_a, uv_b) -> Mesh:
    """Two separate triangles, one facing +z and one facing +x, with the given
    UVs (three (u, v) each)."""
    pos = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (2, 0, 0), (2, 1, 0), (2, 0, 1)]
    mesh = Mesh.from_faces(pos, [[0, 1, 2], [3, 4, 5]], uv=np.array(list(uv_a) + list(uv_b), dtype=float))
    mesh.corner_normals = np.array([(0, 0, 1)] * 3 + [(1, 0, 0)] * 3, dtype=float)
    return mesh


def affine(rotation_axis, angle, scale, translation):
    a = np.asarray(rotation_axis, float) / np.linalg.norm(rotation_axis)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    r = np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k
    m = np.eye(4)
    m[:3, :3] = r * scale
    m[:3, 3] = translation
    return m


MATERIAL = Material(ka=0.15, kd=0.6, ks=0.4, shininess=20.0, base_color=(0.9, 0.5, 0.2),
                    specular_color=(1.0, 0.9, 0.8), ambient_color=(0.5, 0.6, 0.7))
LIGHTS = [Light("POINT", position=(3.0, -2.0, 4.0), color=(1.0, 0.9, 0.8)),
          Light("SUN", axis=(0.3, 0.5, -1.0), color=(0.3, 0.3, 0.4))]
VIEWER = Viewer("PERSPECTIVE", position=(0.5, -6.0, 2.0))


def bake_it(mesh, mode="PHONG", resolution=32, margin=0, material=MATERIAL, **kwargs):
    return bake.bake_texture(mesh, mode, material, LIGHTS, VIEWER, "BLENDER", None, resolution, margin, **kwargs)


# ------------------------------------------------- independent references

def texel_centres_uv(n, idx):
    """``idx (k,) int64`` flat texel indices -> ``(k, 2)`` UV of their centres."""
    return np.stack([(idx % n + 0.5) / n, (idx // n + 0.5) / n], axis=1)


def containing_triangle(uv_tris, points):
    """For each point ``(k, 2)``, a UV triangle of ``uv_tris (t, 3, 2)`` that
    contains it and the barycentrics there (the triangle whose smallest
    barycentric is largest). Returns ``(tri (k,), bc (k, 3), min_bc (k,))``."""
    a, b, c = uv_tris[:, 0], uv_tris[:, 1], uv_tris[:, 2]
    e1, e2 = b - a, c - a
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    ok = np.abs(det) > 1e-15
    det = np.where(ok, det, 1.0)
    tri, bcs, mins = [], [], []
    for start in range(0, len(points), 500):
        p = points[start:start + 500, None, :] - a[None]                  # (k, t, 2)
        b1 = (p[..., 0] * e2[:, 1] - p[..., 1] * e2[:, 0]) / det
        b2 = (e1[:, 0] * p[..., 1] - e1[:, 1] * p[..., 0]) / det
        bc = np.stack([1 - b1 - b2, b1, b2], axis=-1)                      # (k, t, 3)
        worst = np.where(ok, bc.min(axis=-1), -np.inf)
        best = worst.argmax(axis=1)
        rows = np.arange(len(best))
        tri.append(best)
        bcs.append(bc[rows, best])
        mins.append(worst[rows, best])
    return np.concatenate(tri), np.concatenate(bcs), np.concatenate(mins)


def world_corners(mesh):
    """World positions and unit world normals of every triangle corner, by
    hand: ``M p`` and ``normalize(inverse(M3)^T n)``. ``(t, 3, 3)`` each."""
    m = mesh.matrix_world
    p = mesh.positions[mesh.corner_verts[mesh.tri_corners]] @ m[:3, :3].T + m[:3, 3]
    n = mesh.corner_normals[mesh.tri_corners] @ np.linalg.inv(m[:3, :3])
    return p, n / np.linalg.norm(n, axis=-1, keepdims=True)


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def phong_model(P, N, material, lights, viewer):
    """The lighting model of spec 1 written out in float64, for points
    ``P (k, 3)`` with unit normals ``N (k, 3)``:

        I = Ia Ka Cd + sum_l Il (Kd Cd max(0, N.L) + Ks Cs spec_l)

    Phong: R = 2 (N.L) N - L, spec = (R.V)^n where N.L > 0 and R.V > 0.
    Blinn: H = normalize(L + V), spec = (N.H)^n where N.L > 0 and N.H > 0.
    Both also need N.V > 0 (lighting.py: a viewer behind the surface sees no
    highlight). Attenuation NONE.
    """
    cd, cs, ia = (np.array(c, float) for c in (material.base_color, material.specular_color, material.ambient_color))
    out = np.tile(ia * material.ka * cd, (len(P), 1))
    V = unit(np.asarray(viewer.position) - P)
    ndv = np.sum(N * V, axis=1)
    for light in lights:
        L = np.tile(-light.axis, (len(P), 1)) if light.kind == "SUN" else unit(light.position - P)
        ndl = np.sum(N * L, axis=1)
        if material.specular_model == "PHONG":
            R = 2 * ndl[:, None] * N - L
            x = np.sum(R * V, axis=1)
        else:
            x = np.sum(N * unit(L + V), axis=1)
        spec = np.where((ndl > 0) & (x > 0) & (ndv > 0), np.clip(x, 0, 1) ** material.shininess, 0.0)
        out += light.color * (material.kd * cd * np.maximum(ndl, 0)[:, None]
                              + material.ks * cs * spec[:, None])
    return out


# ------------------------------------------------------------ validation

def test_a_mesh_without_uv_map_is_an_error_naming_the_fix():
    mesh = uv_sphere(8, 4)
    mesh.uv = None
    with pytest.raises(ShadingError, match="Smart UV Project"):
        bake_it(mesh)


@pytest.mark.parametrize("resolution", [0, -4, 16385, 2.5, "64", True, None])
def test_resolution_out_of_range_is_an_error(resolution):
    with pytest.raises(ShadingError, match="resolution"):
        bake_it(uv_sphere(8, 4), resolution=resolution)


def test_resolution_limits_are_accepted():
    assert bake.validate_resolution(1) == 1
    assert bake.validate_resolution(16384) == 16384
    assert bake.validate_resolution(np.int32(512)) == 512
    assert bake.validate_resolution(256.0) == 256
    image, stats = bake_it(two_faces([(0, 0), (2, 0), (0, 2)], [(5, 5), (6, 5), (5, 6)]), resolution=1)
    assert image.shape == (1, 1, 4) and stats.covered == 1
    # (u, v) = (0.5, 0.5) on the hypotenuse of (0, 0), (1, 0), (0, 1): a right edge, not covered.
    _, stats = bake_it(two_faces([(0, 0), (1, 0), (0, 1)], [(5, 5), (6, 5), (5, 6)]), resolution=1)
    assert stats.covered == 0


@pytest.mark.parametrize("margin", [-1, 1.5, 4097, "16"])
def test_margin_out_of_range_is_an_error(margin):
    with pytest.raises(ShadingError, match="margin"):
        bake_it(uv_sphere(8, 4), margin=margin)


def test_bad_mode_and_missing_viewer_are_errors():
    with pytest.raises(ShadingError, match="mode"):
        bake_it(uv_sphere(8, 4), mode="TOON")
    with pytest.raises(ShadingError, match="viewer"):
        bake.bake_texture(uv_sphere(8, 4), "PHONG", MATERIAL, LIGHTS, None)


# -------------------------------------------------------------- coverage

def test_one_triangle_covers_exactly_the_texels_computed_by_hand():
    # UV vertices on texel corners (1/8 steps) of an 8 x 8 image. Texel
    # centre x = i + 0.5, y = j + 0.5 (texel units) is inside when x >= 1,
    # y >= 1 and x + y <= 7: i, j >= 1 and i + j <= 5. No centre lies on an edge.
    uv = [(1 / 8, 1 / 8), (6 / 8, 1 / 8), (1 / 8, 6 / 8)]
    image, stats = bake_it(two_faces(uv, [(5, 5), (6, 5), (5, 6)]), mode="FLAT", resolution=8)
    want = np.zeros((8, 8), bool)
    for i, j in [(1, 1), (2, 1), (3, 1), (4, 1), (1, 2), (2, 2), (3, 2), (1, 3), (2, 3), (1, 4)]:
        want[j, i] = True                                   # row j, rows bottom-up
    np.testing.assert_array_equal(image[..., 3] == 1.0, want)
    assert np.all(image[~want] == 0.0)
    assert stats.covered == 10 and stats.overlapping == 0 and stats.samples == 10


def test_rows_are_bottom_up():
    # A triangle in the bottom-left UV corner lands in the first rows.
    image, _ = bake_it(two_faces([(0, 0), (0.5, 0), (0, 0.5)], [(5, 5), (6, 5), (5, 6)]), resolution=16)
    rows = np.flatnonzero(image[..., 3].any(axis=1))
    assert rows.min() == 0 and rows.max() < 8


def test_two_triangles_sharing_an_edge_cover_each_texel_exactly_once():
    # A quad whose UV diagonal passes through texel centres (vertices on
    # centres too): every texel of the half-open square, none twice.
    n = 16
    a, b = 0.5 / n, 12.5 / n
    quad = Mesh.from_faces([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)], [[0, 1, 2, 3]],
                           uv=[(a, a), (b, a), (b, b), (a, b)])
    quad.corner_normals = np.tile([0.0, 0.0, 1.0], (4, 1))
    image, stats = bake_it(quad, mode="GOURAUD", resolution=n)
    want = np.zeros((n, n), bool)
    want[1:13, 0:12] = True       # x in [0.5, 12.5), y in (0.5, 12.5]: columns 0..11, rows 1..12
    np.testing.assert_array_equal(image[..., 3] == 1.0, want)
    assert stats.covered == stats.samples == 144 and stats.overlapping == 0


def test_overlapping_uvs_are_counted_and_the_later_triangle_wins():
    # Texel units at 12 x 12. A covers i, j >= 1, i + j <= 6 (15 texels),
    # B covers i, j >= 2, i + j <= 8 (15 texels); both: i, j >= 2, i + j <= 6
    # (6 texels). The hypotenuse samples (x + y = 8, resp. 10) are outside:
    # right edges.
    s = 1 / 12
    a = [(1 * s, 1 * s), (7 * s, 1 * s), (1 * s, 7 * s)]
    b = [(2 * s, 2 * s), (8 * s, 2 * s), (2 * s, 8 * s)]
    mesh = two_faces(a, b)
    image, stats = bake_it(mesh, mode="FLAT", resolution=12)
    assert stats.covered == 24 and stats.overlapping == 6 and stats.samples == 30
    assert any("6 texels" in w for w in stats.warnings)
    face_rgb = pipelines.shade_flat(mesh, MATERIAL, LIGHTS, VIEWER)
    assert not np.allclose(face_rgb[0], face_rgb[1])
    both = [(i, j) for i in range(12) for j in range(12) if i >= 2 and j >= 2 and i + j <= 6]
    assert len(both) == 6
    for i, j in both:
        np.testing.assert_array_equal(image[j, i, :3], face_rgb[1])       # B, the later one
    np.testing.assert_array_equal(image[1, 1, :3], face_rgb[0])


def test_overlaps_across_bands_match_the_rasterizer_coverage(monkeypatch):
    # Many overlapping UV triangles, the image cut into bands of 8 rows: the
    # winner of every texel is the highest-index triangle covering it.
    monkeypatch.setattr(bake, "BAND_TEXELS", 8 * 96)
    monkeypatch.setattr(bake, "MIN_BAND_ROWS", 8)
    rng = np.random.default_rng(8)
    n_tri = 40
    pos = rng.normal(size=(3 * n_tri, 3))
    mesh = Mesh.from_faces(pos, [[3 * k, 3 * k + 1, 3 * k + 2] for k in range(n_tri)],
                           uv=rng.uniform(0, 1, size=(3 * n_tri, 2)))
    mesh.corner_normals = unit(rng.normal(size=(3 * n_tri, 3)))
    image, stats = bake_it(mesh, mode="FLAT", resolution=96, threads=2)
    cov = raster.coverage(raster.uv_to_pixel(mesh.uv[mesh.tri_corners], 96, 96), 96, 96)
    assert stats.overlapping == cov.overlap > 100
    assert stats.covered == np.count_nonzero(cov.owner >= 0) and stats.samples == cov.samples
    face_rgb = pipelines.shade_flat(mesh, MATERIAL, LIGHTS, VIEWER)
    has = cov.owner >= 0
    np.testing.assert_array_equal(image[has, :3], face_rgb[mesh.tri_faces[cov.owner[has]]])
    np.testing.assert_array_equal(image[..., 3], has.astype(np.float32))


# ----------------------------------------------------------------- modes

def test_phong_bake_of_a_uv_sphere_matches_the_model_at_2000_texels():
    mesh = uv_sphere(32, 16, radius=1.3, matrix_world=affine((1, 2, 0.5), 0.7, 1.5, (0.4, -0.2, 0.3)))
    n = 256
    image, stats = bake_it(mesh, mode="PHONG", resolution=n)
    covered = np.flatnonzero(image[..., 3].reshape(-1) == 1.0)
    assert stats.covered == len(covered) > 0.9 * n * n
    idx = np.random.default_rng(1).choice(covered, 2000, replace=False)
    uv_tris = mesh.uv[mesh.tri_corners]
    tri, bc, min_bc = containing_triangle(uv_tris, texel_centres_uv(n, idx))
    assert min_bc.min() > -1e-6                          # every covered texel lies in a UV triangle
    p, nrm = world_corners(mesh)
    P = np.einsum("kv,kvc->kc", bc, p[tri])
    N = unit(np.einsum("kv,kvc->kc", bc, nrm[tri]))
    want = phong_model(P, N, MATERIAL, LIGHTS, VIEWER)
    got = image.reshape(-1, 4)[idx, :3].astype(np.float64)
    err = np.abs(got - want).max()
    assert err < TOL_PHONG, err
    assert want.max() > 0.5 and (want.max(axis=1) - want.min(axis=1)).max() > 0.1   # a lit, coloured test


@pytest.mark.parametrize("shininess, model", [(7.5, "PHONG"), (64.0, "BLINN")])
def test_phong_bake_with_other_exponents_and_blinn(shininess, model):
    material = Material(ka=0.1, kd=0.5, ks=0.5, shininess=shininess, specular_model=model)
    mesh = uv_sphere(24, 12)
    n = 128
    image, _ = bake_it(mesh, mode="PHONG", resolution=n, material=material)
    covered = np.flatnonzero(image[..., 3].reshape(-1) == 1.0)
    idx = np.random.default_rng(2).choice(covered, 1000, replace=False)
    tri, bc, _ = containing_triangle(mesh.uv[mesh.tri_corners], texel_centres_uv(n, idx))
    p, nrm = world_corners(mesh)
    want = phong_model(np.einsum("kv,kvc->kc", bc, p[tri]), unit(np.einsum("kv,kvc->kc", bc, nrm[tri])),
                       material, LIGHTS, VIEWER)
    err = np.abs(image.reshape(-1, 4)[idx, :3] - want).max()
    assert err < TOL_PHONG, err


def test_gouraud_bake_is_the_barycentric_interpolation_of_the_corner_colours():
    mesh = uv_sphere(20, 10, matrix_world=affine((0, 0, 1), 0.3, 1.0, (0.0, 0.0, 0.5)))
    n = 128
    image, stats = bake_it(mesh, mode="GOURAUD", resolution=n)
    corner_rgb = pipelines.shade_gouraud(mesh, MATERIAL, LIGHTS, VIEWER, "BLENDER")      # (c, 3)
    covered = np.flatnonzero(image[..., 3].reshape(-1) == 1.0)
    assert len(covered) == stats.covered
    tri, bc, min_bc = containing_triangle(mesh.uv[mesh.tri_corners], texel_centres_uv(n, covered))
    assert min_bc.min() > -1e-6
    want = np.einsum("kv,kvc->kc", bc, corner_rgb[mesh.tri_corners[tri]].astype(np.float64))
    err = np.abs(image.reshape(-1, 4)[covered, :3] - want).max()
    assert err < TOL_GOURAUD, err


def test_flat_bake_gives_each_texel_its_face_colour():
    mesh = uv_sphere(12, 6)
    n = 64
    image, _ = bake_it(mesh, mode="FLAT", resolution=n)
    face_rgb = pipelines.shade_flat(mesh, MATERIAL, LIGHTS, VIEWER)
    covered = np.flatnonzero(image[..., 3].reshape(-1) == 1.0)
    tri, _, _ = containing_triangle(mesh.uv[mesh.tri_corners], texel_centres_uv(n, covered))
    np.testing.assert_array_equal(image.reshape(-1, 4)[covered, :3], face_rgb[mesh.tri_faces[tri]])


def test_phong_bake_equals_the_scanline_oracle_shading_each_texel():
    # The lecture's algorithm end to end: the oracle interpolates world
    # positions and normals along scanlines and calls the lighting model at
    # each texel (shade_points in float64).
    mesh = Mesh.from_faces([(0, 0, 0), (1, 0, 0.3), (1, 1, 0), (0, 1, -0.2)], [[0, 1, 2], [0, 2, 3]],
                           uv=[(0.05, 0.1), (0.9, 0.05), (0.85, 0.95), (0.05, 0.1), (0.85, 0.95), (0.1, 0.8)])
    mesh.corner_normals = unit(np.array([(0, 0, 1), (0.3, 0, 1), (0, 0.2, 1), (0, 0, 1), (0, 0.2, 1), (-0.3, 0.1, 1)],
                                        float))
    n = 24
    image, _ = bake_it(mesh, mode="PHONG", resolution=n)
    pixel_tris = raster.uv_to_pixel(mesh.uv[mesh.tri_corners], n, n)
    p, nrm = world_corners(mesh)
    f64 = ShadeOptions(dtype=np.float64)

    def shade(position, normal):
        return shade_points([position], [normal], None, MATERIAL, LIGHTS, VIEWER, f64)[0]

    s = raster.subpixel_bits(pixel_tris, n, n)
    oracle = scanline.scanline_phong(pixel_tris.tolist(), nrm.tolist(), n, n, s, shade, positions=p.tolist())
    assert len(oracle) > 300
    got = image.reshape(-1, 4)
    for pixel, _, rgb in oracle:
        np.testing.assert_allclose(got[pixel, :3], rgb, atol=TOL_PHONG)
    assert np.count_nonzero(got[:, 3]) == len({pixel for pixel, _, _ in oracle})


@pytest.mark.parametrize("mode", ["FLAT", "GOURAUD", "PHONG"])
@pytest.mark.parametrize("normals", ["BLENDER", "MEAN", "AREA", "ANGLE"])
def test_every_mode_and_normal_method_gives_a_finite_image(mode, normals):
    mesh = uv_sphere(10, 5, matrix_world=affine((1, 0, 0), 0.4, (1.0, 2.0, 0.5), (0, 0, 1)))
    image, stats = bake.bake_texture(mesh, mode, MATERIAL, LIGHTS, VIEWER, normals, resolution=48, margin=2)
    assert image.dtype == np.float32 and image.shape == (48, 48, 4)
    assert np.all(np.isfinite(image)) and set(np.unique(image[..., 3])) <= {0.0, 1.0}
    assert stats.covered > 0.8 * 48 * 48 and stats.seconds["total"] >= stats.seconds["shade"] >= 0


def test_bad_corners_change_only_their_own_triangles():
    # A vertex at NaN and an infinite corner normal (the PHONG corner table's
    # per-corner checks, which a finite mesh skips, and the kernel's guards for
    # zero and non-finite lengths): the bake stays finite and covered, every
    # texel keeps at least the ambient term, and every texel of a triangle
    # without a bad corner is what the clean mesh gives.
    clean, bad = uv_sphere(16, 8), uv_sphere(16, 8)
    vertex = 40                                                   # on a middle ring
    bad.positions[vertex] = np.nan
    corner = int(np.flatnonzero(bad.corner_verts != vertex)[7])   # elsewhere
    bad.corner_normals[corner] = (np.inf, 0.0, 0.0)
    n = 64
    want, _ = bake_it(clean, resolution=n)
    got, stats = bake_it(bad, resolution=n)
    assert np.isfinite(got).all()
    owner = raster.coverage(raster.uv_to_pixel(clean.uv[clean.tri_corners], n, n), n, n).owner
    tc = bad.tri_corners
    touched = np.any(bad.corner_verts[tc] == vertex, axis=1) | np.any(tc == corner, axis=1)
    assert touched.sum() >= 2
    covered = owner >= 0
    good = covered & ~touched[np.maximum(owner, 0)]
    assert good.sum() > 0.8 * covered.sum() and (covered & ~good).any()
    np.testing.assert_allclose(got[good], want[good], atol=TOL_GOURAUD, rtol=0)
    assert np.all(got[covered][:, 3] == 1.0)
    # Nothing non-finite reached the model: every texel has at least the
    # ambient term (a NaN would have left it black).
    ambient = MATERIAL.ka * np.array(MATERIAL.ambient_color) * np.array(MATERIAL.base_color)
    assert np.all(got[covered][:, :3] >= ambient - TOL_GOURAUD)


@pytest.mark.parametrize("case", ["plain", "transformed", "bad vertex"])
def test_normals_given_per_vertex_bake_as_the_same_normals_given_per_corner(case):
    # Blender gives a smooth mesh's normals per vertex; the bake then works
    # per vertex (one normalisation and one table per vertex, gathered by the
    # corners). The same normals given per corner go the per-corner way: the
    # images agree, with a transform and with a vertex at NaN (whose corners
    # get the ambient term only).
    m = affine((1, 2, 3), 0.7, (1.5, 0.5, 2.0), (3.0, -1.0, 2.0)) if case == "transformed" else None
    per_corner = uv_sphere(16, 8, matrix_world=m)
    normals = per_corner.positions * 0.5                                      # not unit: renormalised
    if case == "bad vertex":
        per_corner.positions[40] = np.nan
    per_vertex = Mesh(per_corner.positions, per_corner.corner_verts, per_corner.face_starts,
                      per_corner.face_sizes, per_corner.tri_corners, per_corner.tri_faces, uv=per_corner.uv,
                      matrix_world=per_corner.matrix_world, vertex_normals=normals)
    per_corner.corner_normals = per_vertex.vertex_normals[per_corner.corner_verts]
    world = pipelines.world_geometry(per_vertex, "BLENDER", need_faces=False)
    assert world.vertex_normals is not None                                   # the per-vertex way
    assert pipelines.world_geometry(per_corner, "BLENDER", need_faces=False).vertex_normals is None
    n = 64
    want, want_stats = bake_it(per_corner, resolution=n)
    got, stats = bake_it(per_vertex, resolution=n)
    assert stats.covered == want_stats.covered > 0
    assert np.isfinite(got).all()
    np.testing.assert_allclose(got, want, atol=TOL_GOURAUD, rtol=0)


def test_empty_degenerate_and_far_uvs():
    empty = Mesh.from_faces(np.zeros((0, 3)), [], uv=np.zeros((0, 2)), corner_normals=np.zeros((0, 3)))
    image, stats = bake_it(empty, resolution=8, margin=2)
    assert stats.covered == 0 and not image.any()
    nan_uv = two_faces([(np.nan, 0.1), (0.9, 0.1), (0.1, 0.9)], [(0.2, 0.2), (0.2, 0.2), (0.2, 0.2)])
    image, stats = bake_it(nan_uv, resolution=16)
    assert stats.covered == 0 and np.all(np.isfinite(image))
    far = two_faces([(0.1, 0.1), (1e12, 0.1), (0.1, 0.9)], [(5, 5), (6, 5), (5, 6)])
    with pytest.raises(ShadingError, match="UV map"):
        bake_it(far, resolution=16)


# ---------------------------------------------------------------- margin

def brute_force_margin(image, covered, margin):
    """Nearest covered texel (Euclidean between centres; ties: lower row,
    then lower column) for every uncovered texel within ``margin``."""
    out = image.copy()
    cj, ci = np.nonzero(covered)
    h, w = covered.shape
    for j in range(h):
        for i in range(w):
            if covered[j, i]:
                continue
            d2 = (ci - i) ** 2 + (cj - j) ** 2
            if d2.min() <= margin * margin:
                near = np.flatnonzero(d2 == d2.min())
                k = near[np.lexsort((ci[near], cj[near]))[0]]
                out[j, i, :3] = image[cj[k], ci[k], :3]
                out[j, i, 3] = 1.0
    return out


@pytest.mark.parametrize("margin", [0, 1, 2, 5])
def test_margin_fills_exactly_the_texels_within_reach(margin):
    mesh = two_faces([(0.2, 0.3), (0.55, 0.25), (0.3, 0.6)], [(0.7, 0.7), (0.9, 0.75), (0.75, 0.9)])
    plain, _ = bake_it(mesh, mode="GOURAUD", resolution=24, margin=0)
    image, stats = bake_it(mesh, mode="GOURAUD", resolution=24, margin=margin)
    covered = plain[..., 3] == 1.0
    want = brute_force_margin(plain, covered, margin)
    np.testing.assert_array_equal(image, want)
    assert stats.margin_filled == np.count_nonzero(want[..., 3]) - np.count_nonzero(covered)
    if margin:
        assert stats.margin_filled > 0


def test_margin_fill_on_random_masks_equals_brute_force():
    rng = np.random.default_rng(4)
    for trial in range(24):
        h, w = rng.integers(3, 30, 2) if trial < 20 else rng.integers(60, 140, 2)
        covered = rng.random((h, w)) < rng.uniform(0.001, 0.4)
        image = np.zeros((h, w, 4), np.float32)
        image[covered, :3] = rng.random((covered.sum(), 3))
        image[covered, 3] = 1.0
        margin = int(rng.integers(1, 12)) if trial < 16 else int(rng.integers(80, 200))  # wide reach too
        want = brute_force_margin(image, covered, margin)
        got = image.copy()
        margin_mod.fill_margin(got, covered, margin, threads=int(rng.integers(1, 3)))
        np.testing.assert_array_equal(got, want)


def test_margin_fill_of_a_few_holes_equals_brute_force():
    # Mostly covered (a well-packed UV map): few uncovered texels, which the
    # fill gathers at instead of sweeping every block; also blocks of both kinds.
    rng = np.random.default_rng(11)
    for trial in range(12):
        h, w = rng.integers(20, 90, 2)
        covered = rng.random((h, w)) < rng.uniform(0.9, 0.999)
        if trial % 3 == 0:
            covered[: h // 2] = rng.random((h // 2, w)) < 0.3        # a sparse half and a dense half
        image = np.zeros((h, w, 4), np.float32)
        image[covered, :3] = rng.random((covered.sum(), 3))
        image[covered, 3] = 1.0
        margin = int(rng.integers(1, 6))
        assert (~covered).sum() * margin_mod.SPARSE_MARGIN_RATIO < covered.size or trial % 3 == 0
        want = brute_force_margin(image, covered, margin)
        got = image.copy()
        filled = margin_mod.fill_margin(got, covered, margin, threads=int(rng.integers(1, 3)))
        np.testing.assert_array_equal(got, want)
        assert filled == np.count_nonzero(want[..., 3]) - np.count_nonzero(covered)


def test_margin_fill_in_small_blocks_equals_brute_force(monkeypatch):
    # Blocks of a few rows, so that every block's halo reaches into its
    # neighbours (and past the image's edges), sparse and dense blocks alike.
    monkeypatch.setattr(margin_mod, "MARGIN_BLOCK_TEXELS", 1)
    monkeypatch.setattr(margin_mod, "MARGIN_BLOCK_REACHES", 1)
    rng = np.random.default_rng(12)
    for trial in range(16):
        h, w = rng.integers(8, 70, 2)
        density = rng.uniform(0.9, 0.999) if trial % 2 else rng.uniform(0.005, 0.3)
        covered = rng.random((h, w)) < density
        image = np.zeros((h, w, 4), np.float32)
        image[covered, :3] = rng.random((covered.sum(), 3))
        image[covered, 3] = 1.0
        margin = int(rng.integers(1, 9))
        want = brute_force_margin(image, covered, margin)
        got = image.copy()
        filled = margin_mod.fill_margin(got, covered, margin, threads=int(rng.integers(1, 3)))
        np.testing.assert_array_equal(got, want)
        assert filled == np.count_nonzero(want[..., 3]) - np.count_nonzero(covered)


def test_margin_filler_hook_replaces_the_numpy_fill():
    calls = []

    def filler(image, covered, margin):
        calls.append((image.shape, covered.sum(), margin))
        image[~covered] = (1.0, 0.0, 1.0, 1.0)
        return int((~covered).sum())

    image, stats = bake_it(uv_sphere(8, 4), resolution=16, margin=3, margin_filler=filler)
    assert calls and calls[0][2] == 3
    assert np.all(image[..., 3] == 1.0) and stats.margin_filled == calls[0][0][0] ** 2 - calls[0][1]


# ------------------------------------------- progress, threads, memory

def test_progress_runs_from_zero_to_one_and_can_cancel():
    seen = []
    bake_it(uv_sphere(16, 8), resolution=128, margin=4, progress=seen.append, threads=2)
    assert seen[0] == 0.0 and seen[-1] == 1.0 and len(seen) > 3
    assert all(b >= a for a, b in zip(seen, seen[1:]))
    for threads in (1, 2):
        calls = []

        def cancel(fraction):
            calls.append(fraction)
            return fraction < 0.2

        with pytest.raises(bake.Cancelled):
            bake_it(uv_sphere(16, 8), resolution=256, progress=cancel, threads=threads)
        assert calls[-1] >= 0.2


def test_threads_and_chunk_sizes_do_not_change_the_image():
    # The coverage (alpha) is exact integer work: the same bits. The colours
    # are sums that BLAS adds in an order of its choosing, which depends on
    # the CPU and on the block's shape: equal to REORDERED_SUM_RTOL.
    mesh = uv_sphere(16, 8)
    ref, _ = bake_it(mesh, resolution=96, margin=3, threads=1)
    for threads, chunk in ((2, bake.CHUNK_SAMPLES), (3, 50), (1, 1)):
        got, _ = bake_it(mesh, resolution=96, margin=3, threads=threads, chunk_samples=chunk)
        np.testing.assert_array_equal(got[..., 3], ref[..., 3])
        np.testing.assert_allclose(got[..., :3], ref[..., :3], rtol=REORDERED_SUM_RTOL, atol=0)


def test_peak_memory_stays_within_64_bytes_per_texel():
    quad = Mesh.from_faces([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)], [[0, 1, 2, 3]],
                           uv=[(0.02, 0.02), (0.98, 0.02), (0.98, 0.98), (0.02, 0.98)])
    quad.corner_normals = np.tile([0.0, 0.0, 1.0], (4, 1))
    n = 1024
    tracemalloc.start()
    try:
        image, _ = bake_it(quad, resolution=n, margin=16, threads=2)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    # tracemalloc sees NumPy's allocations, not the memory map the image may live in.
    extra = peak - (0 if bake.is_mapped(image) else image.nbytes)
    assert extra < 64 * n * n, extra / (n * n)


def grid_sheet(cells: int) -> Mesh:
    """A flat sheet of ``cells x cells`` quads (``2 cells**2`` triangles) in
    z = 0, UV-mapped onto [0.01, 0.99]^2, with Blender's normals given per
    vertex (+z), as for a smooth mesh; built in bulk."""
    k = cells + 1
    x, y = np.meshgrid(np.linspace(0.0, 1.0, k), np.linspace(0.0, 1.0, k), indexing="xy")
    pos = np.stack([x.ravel(), y.ravel(), np.zeros(k * k)], axis=1)
    a = (np.arange(cells)[:, None] * k + np.arange(cells)[None, :]).ravel()
    corner_verts = np.stack([a, a + 1, a + k + 1, a + k], axis=1).ravel()
    starts = np.arange(0, 4 * cells * cells, 4)
    uv = 0.01 + 0.98 * pos[corner_verts, :2]
    return Mesh(pos, corner_verts, starts, np.full(cells * cells, 4), uv=uv,
                vertex_normals=np.tile([0.0, 0.0, 1.0], (k * k, 1)))


def test_while_the_bands_run_a_phong_bake_holds_no_per_corner_or_uv_triangle_array():
    # What the bake holds while its bands run (measured between bands, from
    # the progress callback, one thread): the vertex table (48 bytes per
    # vertex), each triangle's bands (a few bytes) and the coverage mask, not
    # the UV triangles in pixel space ((t, 3, 2) float64), the per-corner
    # normals or the world positions the vertex table was made of.
    mesh = grid_sheet(300)                                # 180,000 triangles, 90,601 vertices
    n = 512
    held = []

    def progress(fraction):
        if 0.0 < fraction <= 0.9:
            held.append(tracemalloc.get_traced_memory()[0])

    tracemalloc.start()
    try:
        image, stats = bake_it(mesh, resolution=n, margin=0, threads=1, progress=progress)
    finally:
        tracemalloc.stop()
    assert stats.covered > 0.9 * (0.98 * n) ** 2 and len(held) > 1
    image_bytes = 0 if bake.is_mapped(image) else image.nbytes
    bound = 48 * mesh.n_vertices + 8 * mesh.n_triangles + n * n + image_bytes
    assert max(held) < bound, (max(held) - image_bytes) / mesh.n_triangles


def test_image_sized_buffers_are_zeroed_writable_maps_and_bake_the_same(monkeypatch):
    # bake._zeros: below MAPPED_BYTES NumPy's zeros, from it a memory map
    # (bake.is_mapped tells them apart); both zeroed, writable, of the shape
    # and dtype asked for.
    small = bake._zeros((3, 5), bool)
    mapped = bake._zeros((1024, 1024, 4), np.float32)
    assert not bake.is_mapped(small) and bake.is_mapped(mapped)
    for a, shape, dtype in ((small, (3, 5), bool), (mapped, (1024, 1024, 4), np.float32)):
        assert a.shape == shape and a.dtype == dtype and a.flags.writeable and a.flags.c_contiguous
        assert not a.any()
        a[-1, -1] = 1
        assert np.count_nonzero(a) == (1 if dtype is bool else 4)
    # A bake with every buffer mapped gives exactly the image of one with none.
    mesh = uv_sphere(16, 8)
    monkeypatch.setattr(bake, "MAPPED_BYTES", 1 << 62)
    plain, _ = bake_it(mesh, resolution=64, margin=3)
    assert not bake.is_mapped(plain)
    monkeypatch.setattr(bake, "MAPPED_BYTES", 1)
    maps, _ = bake_it(mesh, resolution=64, margin=3)
    assert bake.is_mapped(maps)
    np.testing.assert_array_equal(maps, plain)


@pytest.mark.parametrize("mode", ["FLAT", "GOURAUD", "PHONG", "MIXED"])
def test_relighting_the_kept_texels_is_a_new_bake(mode):
    """keep=True: the surface samples (texels), shaded again under other
    lights and another material, give the texture a new bake gives."""
    from lib_shading.lighting import Light, Material

    mesh = uv_sphere(16, 8)
    face_modes = np.random.default_rng(2).integers(0, 3, mesh.n_faces) if mode == "MIXED" else None
    kw = dict(resolution=64, margin=3, face_modes=face_modes)
    first = bake.bake_texture(mesh, mode, MATERIAL, LIGHTS, VIEWER, "BLENDER", keep=True, **kw)
    assert first.surface.n_samples == first.stats.covered
    other = [Light("POINT", position=(-2.0, 1.0, 2.0)), Light("SUN", axis=(0.3, -0.2, -1.0))]
    shiny = Material(ka=0.2, kd=0.5, ks=0.4, shininess=20.0, base_color=(0.9, 0.6, 0.3))
    again = first.surface.relight(shiny, other, VIEWER)
    fresh = bake.bake_texture(mesh, mode, shiny, other, VIEWER, "BLENDER", **kw).image
    np.testing.assert_allclose(again, fresh, rtol=0, atol=1e-6)
    assert np.abs(again - first.image).max() > 0.05

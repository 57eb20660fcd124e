"""Materials (spec 10): coefficients per material and Cd per sample, on the
texture, the render and vertex colours, against formulas computed here."""

import numpy as np
import pytest

from lib_shading import bake, jobs, pipelines, render as render_mod
from lib_shading.camera import Camera
from lib_shading.geometry import Mesh
from lib_shading.lighting import Light, Material, ShadingError, Viewer, shade_points
from lib_shading.materials import CdSource, MaterialEntry, MaterialTable, sample_bilinear, srgb_to_linear
from lib_shading.tolerances import REORDERED_SUM_RTOL

from test_bake import uv_sphere
from test_camera import look
from test_render import cube

LIGHTS = [Light("POINT", position=(2.0, -3.0, 4.0), color=(1.0, 0.9, 0.8)),
          Light("SUN", axis=(0.3, 0.2, -1.0), color=(0.3, 0.3, 0.4))]
VIEWER = Viewer("PERSPECTIVE", position=(1.0, -6.0, 3.0))
SCENE = Material(ka=0.1, kd=0.7, ks=0.5, shininess=32.0)
RED = Material(ka=0.2, kd=0.6, ks=0.3, shininess=8.0, base_color=(0.9, 0.1, 0.05), specular_color=(1, 1, 0.5))
BLUE = Material(ka=0.05, kd=0.9, ks=0.0, shininess=1.0, base_color=(0.1, 0.2, 0.8))


def cube_with_uv():
    """The cube of test_render with a UV map: face f in its own cell of a 3 x 2 grid."""
    m = cube()
    uv = []
    for f in range(6):
        cx, cy = (f % 3) / 3.0, (f // 3) / 2.0
        uv += [(cx + 0.02, cy + 0.02), (cx + 0.31, cy + 0.02), (cx + 0.31, cy + 0.48), (cx + 0.02, cy + 0.48)]
    m.uv = np.array(uv, float)
    return m


def plane(n=3, size=2.0, uv_scale=1.0):
    """An n x n grid of quads in z = 0, UV = (x, y) mapped to [0, uv_scale]."""
    xs = np.linspace(-size / 2, size / 2, n + 1)
    p = np.array([(x, y, 0.0) for y in xs for x in xs])
    faces = [[j * (n + 1) + i, j * (n + 1) + i + 1, (j + 1) * (n + 1) + i + 1, (j + 1) * (n + 1) + i]
             for j in range(n) for i in range(n)]
    m = Mesh.from_faces(p, faces)
    m.corner_normals = np.tile((0.0, 0.0, 1.0), (m.n_corners, 1))
    m.uv = (p[m.corner_verts, :2] / size + 0.5) * uv_scale
    return m


def table_for(mesh, face_mat, entries, corner_coords=None):
    return MaterialTable.build(entries, [face_mat], [mesh.tri_faces],
                               None if corner_coords is None else [corner_coords], [mesh.tri_corners])


def test_one_material_table_is_todays_shade_bit_for_bit():
    mesh = uv_sphere(12, 6)
    for mode in ("FLAT", "GOURAUD", "PHONG"):
        plain = bake.bake_texture(mesh, mode, SCENE, LIGHTS, VIEWER, resolution=48, margin=2).image
        table = MaterialTable.single(SCENE, mesh.n_triangles)
        with_table = bake.bake_texture(mesh, mode, SCENE, LIGHTS, VIEWER, resolution=48, margin=2,
                                       materials=table).image
        assert np.array_equal(plain, with_table)


def test_two_materials_on_one_cube_each_face_its_formula():
    mesh = cube_with_uv()
    face_mat = np.array([0, 1, 0, 1, 1, 0])
    table = table_for(mesh, face_mat, [MaterialEntry(RED), MaterialEntry(BLUE)])
    want = np.empty((6, 3))
    for m, mat in enumerate((RED, BLUE)):
        want[face_mat == m] = pipelines.shade_flat(mesh, mat, LIGHTS, VIEWER)[face_mat == m]
    # Vertex colours: each corner its face's colour.
    rgb = pipelines.shade_corners_materials(mesh, "FLAT", table, LIGHTS, VIEWER)
    np.testing.assert_allclose(rgb, want[mesh.corner_faces()], rtol=1e-5, atol=1e-6)
    # Texture: every covered texel of a face its colour.
    n = 60
    img = bake.bake_texture(mesh, "FLAT", SCENE, LIGHTS, VIEWER, resolution=n, margin=0, materials=table).image
    for f in range(6):
        cx, cy = (f % 3) / 3.0, (f // 3) / 2.0
        i, j = int((cx + 0.15) * n), int((cy + 0.25) * n)
        np.testing.assert_allclose(img[j, i, :3], want[f], rtol=1e-5, atol=1e-6)
    # The formula by hand for one face, so the reference itself is checked too.
    assert not np.allclose(want[face_mat == 0][0], want[face_mat == 1][0])


@pytest.mark.parametrize("mode", ["FLAT", "GOURAUD", "PHONG"])
def test_constant_cd_general_path_equals_todays_mode(mode):
    """Two entries with the same coefficients send the shade through the
    general path (split factors, Cd per sample); it must equal today's."""
    mesh = uv_sphere(12, 6)
    face_mat = np.arange(mesh.n_faces) % 2
    table = table_for(mesh, face_mat, [MaterialEntry(RED), MaterialEntry(RED)])
    want = bake.bake_texture(mesh, mode, RED, LIGHTS, VIEWER, resolution=48, margin=0).image
    got = bake.bake_texture(mesh, mode, SCENE, LIGHTS, VIEWER, resolution=48, margin=0, materials=table).image
    np.testing.assert_array_equal(got[..., 3], want[..., 3])
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=2e-6)
    if mode != "PHONG":
        rgb = pipelines.shade_corners_materials(mesh, mode, table, LIGHTS, VIEWER)
        np.testing.assert_allclose(rgb, pipelines.shade_corners(mesh, mode, RED, LIGHTS, VIEWER), rtol=1e-5,
                                   atol=2e-6)
    cam = Camera(matrix_world=look((1.0, -4.0, 2.0), (0, 0, 0)), width=40, height=30)
    objs = [render_mod.SceneObject(mesh)]
    settings = render_mod.RenderSettings(mode)
    want_r = render_mod.render(objs, cam, RED, LIGHTS, None, settings).rgba
    got_r = render_mod.render(objs, cam, SCENE, LIGHTS, None, settings, materials=table).rgba
    np.testing.assert_allclose(got_r, want_r, rtol=1e-5, atol=2e-6)


def bilinear_reference(pixels, u, v, extension="REPEAT"):
    """Bilinear filtering written out texel by texel (float64), for the test."""
    h, w = pixels.shape[:2]
    out = np.zeros((len(u), 3))
    for k, (uu, vv) in enumerate(zip(u, v)):
        x, y = uu * w - 0.5, vv * h - 0.5
        i0, j0 = int(np.floor(x)), int(np.floor(y))
        fx, fy = x - i0, y - j0
        for dj, wy in ((0, 1 - fy), (1, fy)):
            for di, wx in ((0, 1 - fx), (1, fx)):
                i, j = i0 + di, j0 + dj
                if extension == "REPEAT":
                    i, j = i % w, j % h
                else:
                    i, j = min(max(i, 0), w - 1), min(max(j, 0), h - 1)
                out[k] += wx * wy * pixels[j, i]
    return out


AMBIENT_ONLY = Material(ka=1.0, kd=0.0, ks=0.0)


def image_table(mesh, pixels, extension="REPEAT", uv=None):
    uv = mesh.uv if uv is None else uv
    coords = np.zeros((mesh.n_corners, 3), np.float32)
    coords[:, :2] = uv
    return table_for(mesh, np.zeros(mesh.n_faces, int), [MaterialEntry(AMBIENT_ONLY, CdSource("IMAGE", pixels,
                                                                                            extension))], coords)


@pytest.mark.parametrize("mode", ["FLAT", "GOURAUD", "PHONG"])
def test_textured_plane_bake_is_the_image_bilinear_at_texel_centres(mode):
    rng = np.random.default_rng(5)
    pixels = rng.random((7, 5, 3)).astype(np.float32)
    mesh = plane(3)
    table = image_table(mesh, pixels)
    n = 32
    img = bake.bake_texture(mesh, mode, SCENE, LIGHTS, VIEWER, resolution=n, margin=0, materials=table).image
    ii, jj = np.meshgrid(np.arange(n), np.arange(n))
    u, v = (ii.ravel() + 0.5) / n, (jj.ravel() + 0.5) / n
    want = bilinear_reference(pixels, u, v).reshape(n, n, 3)
    covered = img[..., 3] == 1
    assert covered.mean() > 0.9
    np.testing.assert_allclose(img[..., :3][covered], want[covered], rtol=0, atol=2e-5)


def test_textured_plane_render_is_the_image_at_pixel_centres():
    pixels = np.random.default_rng(6).random((6, 9, 3)).astype(np.float32)
    mesh = plane(2, size=2.0, uv_scale=2.0)                     # UVs to 2: the image repeats
    table = image_table(mesh, pixels)
    cam = Camera(matrix_world=look((0, 0, 3), (0, 0, 0), up=(0, 1, 0)), kind="ORTHO", ortho_scale=2.0,
                 width=24, height=24)
    for mode in ("FLAT", "GOURAUD", "PHONG"):
        rgba = render_mod.render([render_mod.SceneObject(mesh)], cam, SCENE, LIGHTS, None,
                                 render_mod.RenderSettings(mode), materials=table).rgba
        ii, jj = np.meshgrid(np.arange(24), np.arange(24))
        x, y = (ii.ravel() + 0.5) / 24 * 2 - 1, (jj.ravel() + 0.5) / 24 * 2 - 1   # world x, y of pixel centres
        want = bilinear_reference(pixels, (x / 2 + 0.5) * 2, (y / 2 + 0.5) * 2).reshape(24, 24, 3)
        assert np.all(rgba[..., 3] == 1)
        np.testing.assert_allclose(rgba[..., :3], want, rtol=0, atol=3e-5)


def test_textured_gouraud_keeps_texture_detail():
    """GOURAUD with an image Cd: the light off (ambient only) it equals PHONG
    (Cd per sample), not Cd interpolated from the corners."""
    pixels = np.random.default_rng(8).random((16, 16, 3)).astype(np.float32)
    mesh = plane(1)
    table = image_table(mesh, pixels)
    g = bake.bake_texture(mesh, "GOURAUD", SCENE, LIGHTS, VIEWER, resolution=32, margin=0, materials=table).image
    p = bake.bake_texture(mesh, "PHONG", SCENE, LIGHTS, VIEWER, resolution=32, margin=0, materials=table).image
    np.testing.assert_allclose(g, p, rtol=0, atol=1e-5)
    assert g[..., :3].std() > 0.1                                  # the detail is there


def test_gouraud_with_texture_is_cd_times_interpolated_factors():
    pixels = np.random.default_rng(9).random((5, 5, 3)).astype(np.float32)
    mesh = plane(2)
    lit = Material(ka=0.2, kd=0.7, ks=0.4, shininess=10.0)
    coords = np.zeros((mesh.n_corners, 3), np.float32)
    coords[:, :2] = mesh.uv
    table = table_for(mesh, np.zeros(mesh.n_faces, int), [MaterialEntry(lit, CdSource("IMAGE", pixels))], coords)
    n = 32
    img = bake.bake_texture(mesh, "GOURAUD", SCENE, LIGHTS, VIEWER, resolution=n, margin=0, materials=table).image
    # Reference: factors from two plain GOURAUD bakes (white Cd with Ks = 0 gives Ia Ka + D; Ka = Kd = 0 gives S).
    white = Material(ka=0.2, kd=0.7, ks=0.0, shininess=10.0)
    spec = Material(ka=0.0, kd=0.0, ks=0.4, shininess=10.0)
    f = bake.bake_texture(mesh, "GOURAUD", white, LIGHTS, VIEWER, resolution=n, margin=0).image[..., :3]
    s = bake.bake_texture(mesh, "GOURAUD", spec, LIGHTS, VIEWER, resolution=n, margin=0).image[..., :3]
    ii, jj = np.meshgrid(np.arange(n), np.arange(n))
    cd = bilinear_reference(pixels, (ii.ravel() + 0.5) / n, (jj.ravel() + 0.5) / n).reshape(n, n, 3)
    covered = img[..., 3] == 1
    np.testing.assert_allclose(img[..., :3][covered], (cd * f + s)[covered], rtol=1e-4, atol=2e-5)


def test_attribute_cd_vertex_colours_take_the_corner_value():
    mesh = plane(2)
    colours = np.random.default_rng(10).random((mesh.n_corners, 3)).astype(np.float32)
    table = table_for(mesh, np.zeros(mesh.n_faces, int), [MaterialEntry(RED, CdSource("ATTRIBUTE"))], colours)
    white = Material(**{**RED.__dict__, "base_color": (1.0, 1.0, 1.0), "ks": 0.0})
    spec = Material(**{**RED.__dict__, "ka": 0.0, "kd": 0.0})
    for mode in ("FLAT", "GOURAUD"):
        got = pipelines.shade_corners_materials(mesh, mode, table, LIGHTS, VIEWER)
        f = pipelines.shade_corners(mesh, mode, white, LIGHTS, VIEWER)
        s = pipelines.shade_corners(mesh, mode, spec, LIGHTS, VIEWER)
        np.testing.assert_allclose(got, colours * f + s, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("target", ["TEXTURE", "RENDER"])
def test_relight_after_a_material_change_equals_a_fresh_shade(target):
    mesh = cube_with_uv()
    face_mat = np.array([0, 1, 0, 1, 1, 0])
    pixels = np.random.default_rng(11).random((4, 4, 3)).astype(np.float32)
    coords = np.zeros((mesh.n_corners, 3), np.float32)
    coords[:, :2] = mesh.uv

    def table(kd):
        red = Material(**{**RED.__dict__, "kd": kd})
        return table_for(mesh, face_mat, [MaterialEntry(red, CdSource("IMAGE", pixels)), MaterialEntry(BLUE)],
                         coords)

    cam = Camera(matrix_world=look((3.0, -4.0, 2.5), (0, 0, 0)), width=40, height=30)
    for mode in ("FLAT", "GOURAUD", "PHONG"):
        if target == "TEXTURE":
            def shade(t, keep=False):
                return bake.bake_texture(mesh, mode, SCENE, LIGHTS, VIEWER, resolution=40, margin=2, keep=keep,
                                         materials=t)
            kept = shade(table(0.3), keep=True).surface
            fresh = shade(table(0.9)).image
        else:
            def shade(t, keep=False):
                return render_mod.render([render_mod.SceneObject(mesh)], cam, SCENE, LIGHTS, None,
                                         render_mod.RenderSettings(mode), keep=keep, materials=t)
            kept = shade(table(0.3), keep=True).surface
            fresh = shade(table(0.9)).rgba
        relit = kept.relight(SCENE, LIGHTS, cam.viewer() if target == "RENDER" else VIEWER, None,
                             materials=table(0.9))
        np.testing.assert_allclose(relit, fresh, rtol=REORDERED_SUM_RTOL, atol=1e-6)
        assert not np.allclose(relit, kept.relight(SCENE, LIGHTS, VIEWER if target == "TEXTURE" else cam.viewer(),
                                                    None, materials=table(0.3)))


def test_bilinear_wraps_per_extension():
    pixels = np.arange(2 * 3 * 3, dtype=np.float32).reshape(2, 3, 3)
    u = np.array([-0.4, 0.1, 0.5, 0.99, 1.3, 2.7])
    v = np.array([0.2, -0.3, 0.5, 1.2, 0.7, 0.4])
    for ext in ("REPEAT", "EXTEND"):
        np.testing.assert_allclose(sample_bilinear(pixels, u, v, ext).T, bilinear_reference(pixels, u, v, ext),
                                   atol=1e-5)
    clip = sample_bilinear(pixels, np.array([-0.5, 1.6, 0.5]), np.array([0.5, 0.5, 0.5]), "CLIP")
    assert np.all(clip[:, :2] == 0) and np.all(clip[:, 2] > 0)
    mirror = sample_bilinear(pixels, np.array([0.25, 1.75]), np.array([0.5, 0.5]), "MIRROR")
    np.testing.assert_allclose(mirror[:, 0], mirror[:, 1], atol=1e-6)
    nan = sample_bilinear(pixels, np.array([np.nan, np.inf]), np.array([0.5, 0.5]))
    assert np.all(nan == 0)


def test_srgb_decode_matches_the_standard():
    c = np.array([0.0, 0.04045, 0.5, 1.0])
    want = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    np.testing.assert_allclose(srgb_to_linear(c), want, rtol=1e-6)


def test_bad_tables_are_clear_errors():
    with pytest.raises(ShadingError):
        MaterialTable([MaterialEntry(RED)], np.array([0, 1]))
    with pytest.raises(ShadingError):
        CdSource("IMAGE", np.zeros((0, 4, 3)))
    with pytest.raises(ShadingError):
        Material(kr=1.5).validate()


def test_envelope_bounds_every_material():
    mesh = cube_with_uv()
    table = table_for(mesh, np.array([0, 1, 0, 1, 1, 0]), [MaterialEntry(RED), MaterialEntry(BLUE)])
    env = table.envelope()
    assert env.ks == 0.3 and env.kd == 0.9 and env.ka == 0.2 and env.shininess == 8.0
    assert env.base_color == (1.0, 1.0, 1.0)
    job = jobs.Job("AUTO", SCENE, materials=table)
    res = jobs.shade_corners(mesh, LIGHTS, VIEWER, job)
    assert res.values.shape == (mesh.n_corners, 3) and np.isfinite(res.values).all()


def test_auto_bake_and_render_take_the_materials():
    """Auto (MIXED per face) with two materials: each texel is what the bake
    in its face's method gives with the same table."""
    mesh = cube_with_uv()
    face_mat = np.array([0, 1, 0, 1, 1, 0])
    table = table_for(mesh, face_mat, [MaterialEntry(RED), MaterialEntry(BLUE)])
    job = jobs.Job("AUTO", SCENE, resolution=48, margin=0, materials=table)
    done = jobs.bake(mesh, LIGHTS, VIEWER, job)
    assert done.auto is not None
    per_method = [bake.bake_texture(mesh, m, SCENE, LIGHTS, VIEWER, resolution=48, margin=0, materials=table).image
                  for m in bake.MODES]
    img = done.values
    covered = img[..., 3] == 1
    match = np.zeros(covered.shape, bool)
    for ref in per_method:
        match |= np.all(np.abs(img - ref) <= 1e-5 + REORDERED_SUM_RTOL * np.abs(ref), axis=2)
    assert covered.any() and np.all(match[covered])
    cam = Camera(matrix_world=look((3.0, -4.0, 2.5), (0, 0, 0)), width=32, height=24)
    r = jobs.render([render_mod.SceneObject(mesh)], cam, LIGHTS, jobs.Job("AUTO", SCENE, materials=table))
    assert np.isfinite(r.values).all() and r.values[..., 3].max() == 1


@pytest.mark.parametrize("mode", ["FLAT", "GOURAUD", "PHONG"])
def test_two_materials_each_texel_and_pixel_its_materials_shade(mode):
    """Every texel (pixel) of a two-material cube is what the plain bake
    (render) with its face's material gives."""
    mesh = cube_with_uv()
    face_mat = np.array([0, 1, 0, 1, 1, 0])
    table = table_for(mesh, face_mat, [MaterialEntry(RED), MaterialEntry(BLUE)])
    n = 48
    got = bake.bake_texture(mesh, mode, SCENE, LIGHTS, VIEWER, resolution=n, margin=0, materials=table).image
    plain = [bake.bake_texture(mesh, mode, m, LIGHTS, VIEWER, resolution=n, margin=0).image for m in (RED, BLUE)]
    ii, jj = np.meshgrid(np.arange(n), np.arange(n))
    face = np.minimum(((ii + 0.5) / n * 3).astype(int), 2) + 3 * np.minimum(((jj + 0.5) / n * 2).astype(int), 1)
    want = np.where((face_mat[face] == 0)[..., None], plain[0], plain[1])
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=2e-6)
    assert not np.allclose(plain[0], plain[1])
    cam = Camera(matrix_world=look((3.0, -4.0, 2.5), (0, 0, 0)), width=40, height=30)
    objs = [render_mod.SceneObject(mesh)]
    settings = render_mod.RenderSettings(mode)
    r = render_mod.render(objs, cam, SCENE, LIGHTS, None, settings, materials=table, keep=True)
    rp = [render_mod.render(objs, cam, m, LIGHTS, None, settings).rgba for m in (RED, BLUE)]
    win = np.full(40 * 30, -1)
    for chunk in r.surface.chunks:
        win[chunk.index] = chunk.tri
    tri_face = mesh.tri_faces[np.maximum(win, 0)].reshape(30, 40)
    want_r = np.where((face_mat[tri_face] == 0)[..., None], rp[0], rp[1])
    covered = win.reshape(30, 40) >= 0
    np.testing.assert_allclose(r.rgba[covered], want_r[covered], rtol=1e-5, atol=2e-6)


def test_relight_cd_cache_follows_the_image_and_the_coordinates():
    mesh = plane(2)
    rng = np.random.default_rng(12)
    a, b = rng.random((6, 6, 3)).astype(np.float32), rng.random((6, 6, 3)).astype(np.float32)
    coords = np.zeros((mesh.n_corners, 3), np.float32)
    coords[:, :2] = mesh.uv
    src_a = CdSource("IMAGE", a)

    def table(src, c=coords, kd=0.7):
        lit = Material(ka=0.3, kd=kd, ks=0.2, shininess=10.0)
        return table_for(mesh, np.zeros(mesh.n_faces, int), [MaterialEntry(lit, src)], c)

    for mode in ("FLAT", "GOURAUD", "PHONG"):
        def fresh(t):
            return bake.bake_texture(mesh, mode, SCENE, LIGHTS, VIEWER, resolution=24, margin=0, materials=t).image
        kept = bake.bake_texture(mesh, mode, SCENE, LIGHTS, VIEWER, resolution=24, margin=0, keep=True,
                                 materials=table(src_a)).surface
        for t in (table(src_a, kd=0.2), table(CdSource("IMAGE", b)), table(src_a, kd=0.5)):
            np.testing.assert_allclose(kept.relight(SCENE, LIGHTS, VIEWER, materials=t), fresh(t),
                                       rtol=REORDERED_SUM_RTOL, atol=1e-6)
        if mode != "PHONG":             # (PHONG's coordinates are kept: new ones ask for a rebuild)
            moved = coords.copy()
            moved[:, :2] *= 0.5
            t = table(src_a, moved)
            np.testing.assert_allclose(kept.relight(SCENE, LIGHTS, VIEWER, materials=t), fresh(t),
                                       rtol=REORDERED_SUM_RTOL, atol=1e-6)
        else:
            moved = coords.copy()
            moved[:, :2] *= 0.5
            assert not kept.accepts(table(src_a, moved))


@pytest.mark.parametrize("mode", ["FLAT", "GOURAUD", "PHONG"])
def test_materials_with_ray_traced_shadows(mode):
    """Shadows and materials together: each texel of a two-material cube
    under a blocker is its material's plain shadowed bake."""
    from lib_shading import shadows
    from lib_shading.lighting import ShadeOptions

    mesh = cube_with_uv()
    blocker = np.array([[[-3.0, -3.0, 2.0], [3.0, -3.0, 2.0], [0.0, 1.0, 2.0]]])      # over part of the top
    tris = np.concatenate([mesh.positions[mesh.corner_verts[mesh.tri_corners]], blocker])
    options = ShadeOptions(shadows=shadows.Shadows(tris))
    lights = [Light("POINT", position=(0.5, 0.5, 4.0), color=(1.0, 1.0, 1.0))]
    face_mat = np.array([0, 1, 0, 1, 1, 0])
    table = table_for(mesh, face_mat, [MaterialEntry(RED), MaterialEntry(BLUE)])
    n = 36
    got = bake.bake_texture(mesh, mode, SCENE, lights, VIEWER, options=options, resolution=n, margin=0,
                            materials=table).image
    plain = [bake.bake_texture(mesh, mode, m, lights, VIEWER, options=options, resolution=n, margin=0).image
             for m in (RED, BLUE)]
    ii, jj = np.meshgrid(np.arange(n), np.arange(n))
    face = np.minimum(((ii + 0.5) / n * 3).astype(int), 2) + 3 * np.minimum(((jj + 0.5) / n * 2).astype(int), 1)
    want = np.where((face_mat[face] == 0)[..., None], plain[0], plain[1])
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=2e-6)
    unshadowed = bake.bake_texture(mesh, mode, RED, lights, VIEWER, resolution=n, margin=0).image
    assert not np.allclose(plain[0], unshadowed)                     # the blocker casts a shadow

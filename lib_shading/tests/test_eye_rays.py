"""Ray-cast visibility (lib_shading.eye_rays) against the rasterizer, on the
render tests' scenes: sample for sample, the same triangle, except where the
sample centre lies on a triangle's edge within float rounding (measured in
samples from the projected edge, in float64, independently of both); and
where the triangle is the same, the same colour to float32 rounding.

Each scene prints the share of samples whose triangle differs.
"""

import numpy as np
import pytest

from conftest import make_uv_sphere
from lib_shading import surface
from lib_shading.camera import Camera
from lib_shading.evaluation import analytic, sweep
from lib_shading.lighting import Light, Material, ShadeOptions, ShadingError
from lib_shading.render import RenderSettings, SceneObject, render
from lib_shading.tolerances import EYE_RAY_COLOUR_ATOL, EYE_RAY_EDGE_TIE, EYE_RAY_EDGE_TIE_REL
from test_camera import look
from test_render import DIFFUSE, cube, grazing_scene, quad
from test_render_hidden import LIGHTS, MATERIAL, camera, grid_cube, moved, torus

SHINY = Material(ka=0.2, kd=0.5, ks=0.4, shininess=20.0, base_color=(0.9, 0.6, 0.3))


def scene_floor_and_cube():
    floor, cam, light = grazing_scene()
    c = cube(0.5)
    c.matrix_world = np.eye(4)
    c.matrix_world[:3, 3] = (0.3, 3.0, 0.5)
    return [SceneObject(floor), SceneObject(c)], cam, SHINY, [light]


def scene_near_plane():
    floor = quad([[-5, -20, 0], [5, -20, 0], [5, 20, 0], [-5, 20, 0]], normal=(0, 0, 1))
    cam = Camera(matrix_world=look((0, 0, 0.5), (0, 4, 0)), width=48, height=48, lens=18, clip_start=0.5)
    return [SceneObject(floor)], cam, DIFFUSE, [Light("POINT", position=(0.0, 1.0, 0.3))]


def scene_inside_cube():
    cam = Camera(matrix_world=look((0, 0, 0), (0, 1, 0)), width=32, height=24, lens=20, clip_start=0.1)
    return [SceneObject(cube(2.0))], cam, DIFFUSE, [Light("POINT", position=(0, 0, 0))]


def scene_ortho_plane():
    n = np.array([0.0, -0.5, 1.0]) / np.sqrt(1.25)
    u = np.array([1.0, 0, 0])
    v = np.cross(n, u)
    plane = quad([(-2 * u - 2 * v), (2 * u - 2 * v), (2 * u + 2 * v), (-2 * u + 2 * v)], normal=n)
    cam = Camera(matrix_world=look((0, -6, 6), (0, 0, 0)), kind="ORTHO", ortho_scale=3.0, width=30, height=30)
    return [SceneObject(plane)], cam, Material(ka=0.0, kd=0.5, ks=0.5, shininess=10.0), \
        [Light("SUN", axis=(0.2, 0.6, -1.0))]


def scene_diagonal_quad():
    # Its diagonal runs through sample centres: every one a shared-edge tie.
    cam = Camera(matrix_world=look((0, 0, 5), (0, 0, 0), up=(0, 1, 0)), kind="ORTHO", ortho_scale=8.0,
                 width=32, height=32)
    return [SceneObject(quad([[-2, -2, 0], [2, -2, 0], [2, 2, 0], [-2, 2, 0]]))], cam, DIFFUSE, \
        [Light("POINT", position=(0.5, 0.3, 3.0))]


def scene_guard_band():
    # Clipped to the guard band by the rasterizer. (At 1e7 units, as in
    # test_render, the ray test's float32 edge functions on such large
    # coordinates move the diagonal by tens of samples and leave holes:
    # documented in the README.)
    big = 1e3
    floor = quad([[-big, -big, 0], [big, -big, 0], [big, big, 0], [-big, big, 0]], normal=(0, 0, 1))
    cam = Camera(matrix_world=look((0, 0, 0.5), (0, 0.5, 0)), width=48, height=40, lens=18, clip_start=0.1)
    return [SceneObject(floor)], cam, DIFFUSE, [Light("POINT", position=(0.2, 1.0, 0.4))]


def scene_sphere():
    return [SceneObject(make_uv_sphere(64, 32))], camera(), MATERIAL, LIGHTS


def scene_sphere_ortho():
    return [SceneObject(make_uv_sphere(48, 24))], camera(kind="ORTHOGRAPHIC", ortho_scale=3.0), MATERIAL, LIGHTS


def scene_torus():
    return [SceneObject(torus())], camera((0.5, -3.0, 2.2)), MATERIAL, LIGHTS


def scene_grid_cube():
    return [SceneObject(grid_cube())], camera((2.5, -3.5, 2.0)), MATERIAL, LIGHTS


def scene_two_spheres():
    a = make_uv_sphere(48, 24)
    b = moved(make_uv_sphere(40, 20), offset=(0.7, -0.3, 0.2), scale=(0.8, 0.8, 0.8))
    return [SceneObject(a), SceneObject(b)], camera(), MATERIAL, LIGHTS


def scene_mirrored_sphere():
    return [SceneObject(moved(make_uv_sphere(48, 24), scale=(-1, 1, 1)))], camera(), MATERIAL, LIGHTS


def scene_sphere_cut_by_near_plane():
    return [SceneObject(make_uv_sphere(48, 24))], camera((0.0, -1.5, 0.0), clip_start=0.8), MATERIAL, LIGHTS


def scene_inside_sphere():
    cam = camera((0.0, 0.0, 0.0), (0, 1, 0), lens=20, clip_start=0.05)
    return [SceneObject(make_uv_sphere(48, 24))], cam, MATERIAL, LIGHTS


def scene_shifted_vertical_fit():
    cam = Camera(matrix_world=look((0.3, -4.0, 1.2), (0, 0, 0)), width=70, height=110, lens=35,
                 sensor_fit="VERTICAL", shift_x=0.12, shift_y=-0.08, pixel_aspect_x=1.0, pixel_aspect_y=1.3)
    return [SceneObject(make_uv_sphere(40, 20))], cam, MATERIAL, LIGHTS


def scene_sweep_sphere():
    sc = analytic.make_scene("sphere", 12)
    return [SceneObject(sc.mesh, "sphere")], sweep.render_camera(sc, 64), sc.material, sc.lights


SCENES = {f.__name__[6:]: f for f in (
    scene_floor_and_cube, scene_near_plane, scene_inside_cube, scene_ortho_plane, scene_diagonal_quad,
    scene_guard_band, scene_sphere, scene_sphere_ortho, scene_torus, scene_grid_cube, scene_two_spheres,
    scene_mirrored_sphere, scene_sphere_cut_by_near_plane, scene_inside_sphere, scene_shifted_vertical_fit,
    scene_sweep_sphere)}


def sample_maps(res, material, lights, cam):
    """Per screen sample of a kept render: the triangle (-1: none) and the
    shaded RGBA, from its surface samples."""
    buf = res.surface
    shader = buf.shader(buf.lighting(material, lights, cam.viewer(), None))
    n = buf.width * buf.height
    tri = np.full(n, -1, np.int64)
    rgba = np.zeros((n, 4), np.float32)
    for chunk in buf.chunks:
        tri[chunk.index] = chunk.tri
        rgba[chunk.index] = shader.shade(chunk)
    return tri, rgba


def edge_distance(objects, cam, s, tri, index):
    """How far, as a share of the tie tolerance, each sample centre
    ``index`` is from the nearest edge of its global triangle ``tri`` (float64):
    the sample's ray meets the triangle's plane; the distance there to the
    nearest edge line, against EYE_RAY_EDGE_TIE samples at that depth plus
    EYE_RAY_EDGE_TIE_REL of the triangle's coordinates and distance (float32
    rounding in the ray test). Below 1: a tie."""
    from lib_shading import pipelines

    every = np.concatenate([pipelines.world_geometry(o.mesh, None).positions[o.mesh.corner_verts[o.mesh.tri_corners]]
                            for o in objects])
    centre = 0.5 * (every.reshape(-1, 3).min(axis=0) + every.reshape(-1, 3).max(axis=0))
    pos = every[tri]                                                          # (k, 3, 3)
    j, i = np.divmod(index, cam.width * s)
    o, d = cam.pixel_ray((i + 0.5) / s, (j + 0.5) / s)                        # d: unit depth
    n = np.cross(pos[:, 1] - pos[:, 0], pos[:, 2] - pos[:, 0])
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.einsum("ij,ij->i", pos[:, 0] - o, n) / np.einsum("ij,ij->i", d, n)
        p = o + t[:, None] * d
        best = np.full(len(tri), np.inf)
        for a, b in ((0, 1), (1, 2), (2, 0)):
            e = pos[:, b] - pos[:, a]
            q = p - pos[:, a]
            along = np.einsum("ij,ij->i", q, e) / np.einsum("ij,ij->i", e, e)
            dist = np.linalg.norm(q - along[:, None] * e, axis=1)
            best = np.minimum(best, np.where(np.isfinite(dist), dist, np.inf))
        size = (1.0 if cam.orthographic else t) / (cam.scale * s)              # scene units per sample
        scale = np.abs(pos - centre).max(axis=(1, 2)) + np.abs(t) * np.linalg.norm(d, axis=1)
        return best / (EYE_RAY_EDGE_TIE * size + EYE_RAY_EDGE_TIE_REL * scale)


def agreement(objects, cam, material, lights, settings):
    """Render rasterized and ray cast; returns (share of samples whose
    triangle differs, largest colour difference where it is the same)."""
    common = dict(settings=settings, keep=True, threads=1)
    raster = render(objects, cam, material, lights, **common)
    rays = render(objects, cam, material, lights, settings=RenderSettings(**{**vars(settings), "visibility": "RAYS"}),
                  keep=True, threads=2)
    assert rays.rays == cam.width * cam.height * settings.supersample ** 2
    t_r, c_r = sample_maps(raster, material, lights, cam)
    t_y, c_y = sample_maps(rays, material, lights, cam)
    differ = np.flatnonzero(t_r != t_y)
    s = settings.supersample
    for tri in (t_r, t_y):
        has = differ[tri[differ] >= 0]
        if len(has):
            d = edge_distance(objects, cam, s, tri[has], has)
            assert d.max() <= 1.0, f"a sample {d.max():.3g} times the tie distance from its triangle's edges differs"
    same = np.flatnonzero((t_r == t_y) & (t_r >= 0))
    assert len(same) > 0
    diff = np.abs(c_r[same] - c_y[same]).max() if len(same) else 0.0
    assert diff <= EYE_RAY_COLOUR_ATOL
    return len(differ) / len(t_r), float(diff)


CASES = [("PHONG", 1, "PERSPECTIVE"), ("GOURAUD", 2, "PERSPECTIVE"), ("FLAT", 1, "PERSPECTIVE"),
         ("PHONG", 2, "AFFINE")]


@pytest.mark.parametrize("name", list(SCENES))
@pytest.mark.parametrize("mode,s,interp", CASES)
def test_rays_and_rasterizer_see_the_same_samples(name, mode, s, interp):
    objects, cam, material, lights = SCENES[name]()
    if interp == "AFFINE" and name in ("floor_and_cube", "near_plane", "guard_band", "sphere_cut_by_near_plane",
                                       "inside_sphere", "inside_cube"):
        pytest.skip("clipped triangles interpolate apart in screen space (documented)")
    settings = RenderSettings(mode, "ANGLE", interp, s)
    share, diff = agreement(objects, cam, material, lights, settings)
    print(f"{name} {mode} s={s} {interp}: {100 * share:.4f} % of samples differ, colour {diff:.2g}")


def test_mixed_mode_and_back_face_culling_agree():
    t = torus()
    modes = np.random.default_rng(3).integers(0, 3, t.n_faces).astype(np.int8)
    agreement([SceneObject(t, face_modes=modes)], camera((0.5, -3.0, 2.2)), MATERIAL, LIGHTS,
              RenderSettings("MIXED", "ANGLE", supersample=2))
    # Inside a culled cube (every wall faces away: none drawn), a sphere in front.
    cam = camera((0.0, -1.7, 0.3), (0, 1, 0), lens=20, clip_start=0.05)
    objects = [SceneObject(cube(2.0), cull_backfaces=True), SceneObject(make_uv_sphere(24, 12))]
    share, _ = agreement(objects, cam, MATERIAL, LIGHTS, RenderSettings("PHONG", "ANGLE"))
    res = render(objects, cam, MATERIAL, LIGHTS, settings=RenderSettings("PHONG", "ANGLE", visibility="RAYS"))
    assert 0 < res.pixels < cam.width * cam.height


def test_a_depth_tie_gives_the_same_image():
    """Coplanar copies of one square: the rasterizer gives the tie to the
    earlier object, the ray to one of the two (documented); the same
    surface, so the same image."""
    a = quad([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]])
    b = quad([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]])
    cam = Camera(matrix_world=look((0, -3, 3), (0, 0, 0)), width=24, height=24)
    light = [Light("POINT", position=(0.3, -1.0, 2.0))]
    images = [render([SceneObject(a), SceneObject(b)], cam, SHINY, light,
                     settings=RenderSettings("PHONG", visibility=v)).rgba for v in ("RASTER", "RAYS")]
    assert images[0][..., 3].sum() > 100
    np.testing.assert_allclose(images[1], images[0], rtol=0, atol=EYE_RAY_COLOUR_ATOL)


def test_bad_visibility_is_an_error():
    objects, cam, material, lights = scene_sphere()
    with pytest.raises(ShadingError, match="visibility must be RASTER or RAYS"):
        render(objects, cam, material, lights, settings=RenderSettings(visibility="SCANLINE"))


def test_far_plane_and_empty_scene():
    objects, cam, material, lights = scene_sphere()
    cam.clip_end = 3.6                                 # cuts the sphere (3.2 to 5.2 away)
    cam._setup()
    agreement(objects, cam, material, lights, RenderSettings("PHONG", "ANGLE"))
    res = render([], cam, material, lights, settings=RenderSettings(visibility="RAYS"))
    assert res.pixels == 0 and res.rgba.max() == 0


def test_materials_and_an_image_base_colour_agree():
    """Two materials, one with Cd from an image (PHONG samples carry their Cd
    coordinates, GOURAUD and FLAT their corner weights): the same samples."""
    from lib_shading.materials import CdSource, MaterialEntry, MaterialTable
    from test_materials import plane

    floor = plane(4, size=4.0)
    ball = make_uv_sphere(32, 16)
    ball.matrix_world = np.eye(4)
    ball.matrix_world[:3, 3] = (0.3, 0.2, 1.0)
    pixels = np.random.default_rng(4).random((8, 8, 3)).astype(np.float32)
    coords = [np.zeros((ball.n_corners, 3), np.float32), np.zeros((floor.n_corners, 3), np.float32)]
    coords[1][:, :2] = floor.uv
    table = MaterialTable.build([MaterialEntry(SHINY), MaterialEntry(MATERIAL, CdSource("IMAGE", pixels))],
                                [np.zeros(ball.n_faces, int), np.ones(floor.n_faces, int)],
                                [ball.tri_faces, floor.tri_faces], coords, [ball.tri_corners, floor.tri_corners])
    cam = camera((0.5, -4.5, 2.5), (0, 0, 0.3))
    objects = [SceneObject(ball), SceneObject(floor)]
    for mode, s in (("PHONG", 1), ("GOURAUD", 2), ("FLAT", 1)):
        settings = RenderSettings(mode, "ANGLE", supersample=s)
        raster = render(objects, cam, MATERIAL, LIGHTS, settings=settings, materials=table)
        rays = render(objects, cam, MATERIAL, LIGHTS, settings=RenderSettings(**{**vars(settings), "visibility": "RAYS"}),
                      materials=table)
        same = (raster.rgba[..., 3] == 1) & (rays.rgba[..., 3] == 1) & raster.interior_face & rays.interior_face
        assert same.sum() > 2000
        np.testing.assert_allclose(rays.rgba[same], raster.rgba[same], rtol=0, atol=EYE_RAY_COLOUR_ATOL)

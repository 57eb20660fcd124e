"""Auto mode: within its tolerance on every sweep scene, against the Phong
bake of the same mesh and against the analytic truth; it picks the cheaper
methods where Phong is not needed (its cost is measured by the sweep)."""

import numpy as np
import pytest

from lib_shading import auto, bake
from lib_shading.evaluation import analytic, metrics

RES = 512


def _run(name, seg, tol, res=RES):
    """The texture target's Auto (choose, then one MIXED bake) and the PHONG
    bake: ``(scene, covered (N, N) bool, auto rgb (k, 3), phong rgb (k, 3), choice, stats)``."""
    sc = analytic.make_scene(name, seg)
    choice = auto.choose(sc.mesh, sc.material, sc.lights, sc.viewer, tol, texels=auto.expected_texels(sc.mesh, res))
    mixed = bake.bake_texture(sc.mesh, bake.MIXED, sc.material, sc.lights, sc.viewer, resolution=res, margin=0,
                              face_modes=choice.face_method)
    phong = bake.bake_texture(sc.mesh, "PHONG", sc.material, sc.lights, sc.viewer, resolution=res, margin=0)
    covered = phong.image[..., 3] == 1.0
    return sc, covered, mixed.image[covered][:, :3], phong.image[covered][:, :3], choice, mixed.stats


@pytest.mark.parametrize("name", analytic.SCENES)
@pytest.mark.parametrize("seg", [8, 32, 128])
@pytest.mark.parametrize("tol", [0.005, 0.02, 0.05])
def test_auto_within_tolerance_of_phong_and_truth(name, seg, tol):
    sc, covered, rgb, phong, choice, stats = _run(name, seg, tol)
    assert metrics.max_error(rgb, phong) <= tol
    truth = sc.truth_texture(RES)[covered]
    # Against the true surface, Auto adds at most the tolerance to the mesh's own error.
    assert metrics.max_error(rgb, truth) <= metrics.max_error(phong, truth) + tol
    r = choice.report
    assert sum(r.counts.values()) == sc.mesh.n_faces
    assert sum(stats.mode_texels.values()) == stats.covered == int(covered.sum())
    assert r.reason


def test_cube_is_all_flat_and_the_reason_says_so():
    choice = _run("cube", 32, 0.001, res=1024)[4]          # at 512^2 the estimate would cost more than it saves
    assert choice.report.counts == {"FLAT": 96, "GOURAUD": 0, "PHONG": 0}
    assert choice.report.object_method == "FLAT" and "flat" in choice.report.reason


def test_sharp_highlight_on_coarse_sphere_needs_phong_where_its_peak_is():
    choice = _run("sphere", 16, 0.01, res=1024)[4]
    c = choice.report.counts
    assert c["PHONG"] > 0 and c["FLAT"] > 0
    assert choice.report.peak_faces > 0 and "PHONG" in choice.report.reasons


def test_wider_tolerance_never_uses_more_expensive_methods():
    sc = analytic.make_scene("torus", 64)
    prev = None
    for tol in (0.002, 0.01, 0.05, 0.2):
        m = auto.choose(sc.mesh, sc.material, sc.lights, sc.viewer, tol, texels=RES * RES).face_method
        if prev is not None:
            assert np.all(m <= prev)
        prev = m


def test_vertex_colours_never_choose_phong():
    sc = analytic.make_scene("sphere", 16)
    rgb, choice = auto.shade_auto_corners(sc.mesh, sc.material, sc.lights, sc.viewer, 0.001)
    assert choice.report.counts["PHONG"] == 0 and rgb.shape == (sc.mesh.n_corners, 3)


def test_small_faces_fall_back_to_phong_and_say_why():
    sc = analytic.make_scene("sphere", 128)
    choice = auto.choose(sc.mesh, sc.material, sc.lights, sc.viewer, 0.02, texels=64 * 64)
    assert choice.report.counts["PHONG"] == sc.mesh.n_faces and "cost" in choice.report.reason


@pytest.mark.parametrize("name,seg", [("cube", 32), ("plane", 32), ("sphere", 48)])
def test_where_phong_is_not_needed_auto_shades_few_texels_with_it(name, seg):
    *_, choice, stats = _run(name, seg, 0.02, res=1024)
    assert choice.report.counts["PHONG"] < 0.05 * choice.report.faces
    assert stats.mode_texels["PHONG"] < 0.05 * stats.covered


def test_bad_tolerance_is_rejected():
    sc = analytic.make_scene("cube", 8)
    for bad in (0, -1, float("nan")):
        with pytest.raises(ValueError):
            auto.choose(sc.mesh, sc.material, sc.lights, sc.viewer, bad)


# Auto's pixel estimate for a render (auto.expected_pixels) against the
# projected areas worked out by hand. The camera sits at the origin and looks
# down -Z (identity matrix): a point (x, y, -d) lands at x * s / d pixels
# from the centre for a perspective camera (s = lens * width / sensor width),
# at x * width / ortho_scale for an orthographic one.

def _square(side, depth, facing_camera=True):
    from lib_shading.geometry import Mesh

    h = side / 2.0
    pos = [(-h, -h, -depth), (h, -h, -depth), (h, h, -depth), (-h, h, -depth)]
    face = [0, 1, 2, 3] if facing_camera else [3, 2, 1, 0]
    return Mesh.from_faces(pos, [face])


def test_expected_pixels_of_a_square_is_its_projected_area():
    from lib_shading.camera import Camera

    persp = Camera(width=200, height=200, lens=50.0, sensor_width=36.0, sensor_fit="HORIZONTAL")
    s = 50.0 * 200 / 36.0
    for facing in (True, False):                          # seen from behind: its back faces count
        assert auto.expected_pixels(_square(0.5, 4.0, facing), persp) == round((0.5 * s / 4.0) ** 2)
    ortho = Camera(kind="ORTHO", width=200, height=200, ortho_scale=6.0, sensor_fit="HORIZONTAL")
    assert auto.expected_pixels(_square(1.5, 4.0), ortho) == round((1.5 * 200 / 6.0) ** 2)
    assert auto.expected_pixels(_square(100.0, 4.0), persp) == 200 * 200      # at most the frame
    assert auto.expected_pixels(_square(0.5, -4.0), persp) == 0               # behind the camera


def test_expected_pixels_of_a_closed_cube_counts_one_side():
    from conftest import make_cube
    from lib_shading.camera import Camera

    ortho = Camera(kind="ORTHO", width=200, height=200, ortho_scale=6.0, sensor_fit="HORIZONTAL")
    cube = make_cube(half=0.75, center=(0.0, 0.0, -5.0))       # seen face-on: one 1.5 x 1.5 face
    assert auto.expected_pixels(cube, ortho) == round((1.5 * 200 / 6.0) ** 2)


def test_facing_faces_are_those_seen_from_the_front_and_only_they_are_estimated():
    from lib_shading.camera import Camera

    persp = Camera(width=200, height=200, lens=50.0, sensor_width=36.0, sensor_fit="HORIZONTAL")
    assert auto.facing_faces(_square(0.5, 4.0, True), persp).tolist() == [True]
    assert auto.facing_faces(_square(0.5, 4.0, False), persp).tolist() == [False]      # its back
    assert auto.facing_faces(_square(0.5, -4.0, True), persp).tolist() == [False]      # behind the camera
    # A closed sphere seen from outside: under half its faces face the camera;
    # the others take Phong without an estimate, the estimated ones as before.
    sc = analytic.make_scene("sphere", 24)
    cam = Camera(matrix_world=np.array([[1, 0, 0, 0], [0, 0, -1, -5.0], [0, 1, 0, 0], [0, 0, 0, 1.0]]),
                 width=256, height=256)
    front = auto.facing_faces(sc.mesh, cam)
    assert 0.25 < front.mean() < 0.5                  # from 5 radii away a cap of 0.4 of the area faces it
    tex = 10 ** 6
    every = auto.choose(sc.mesh, sc.material, sc.lights, cam.viewer(), 0.02, texels=tex, target="RENDER")
    some = auto.choose(sc.mesh, sc.material, sc.lights, cam.viewer(), 0.02, texels=tex, target="RENDER", faces=front)
    assert (some.face_method[~front] == auto.PHONG).all()
    np.testing.assert_array_equal(some.face_method[front], every.face_method[front])

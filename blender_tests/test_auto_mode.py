"""Auto as a mode of Shade, through the installed extension.

Auto picks per face the cheapest of flat, Gouraud and Phong whose estimated
error against Phong on the same mesh is within the tolerance
(``lib_shading.auto``), and the texture bake then shades each face in its
method (``bake`` ``face_modes``). What is checked here:

- texture: a cube under a sun seen by an orthographic camera is all flat
  (flat is exact there), and equal to the Flat bake; a coarse sphere with a
  sharp highlight takes Phong on some faces, and the result stays within the
  tolerance of a Phong bake of the same mesh at every covered texel;
- vertex colours: never Phong; a corner of a face that Auto made flat holds
  the face colour, which is within the tolerance of Gouraud's colour at that
  corner (the corner deviation is part of the flat estimate, so this is what
  the estimate bounds per corner); Gouraud faces hold Gouraud's colours
  exactly;
- render: each pixel of an Auto render is the pixel of the Flat, Gouraud or
  Phong render of the same view (each face in its method), the faces that
  are not Phong stay within the tolerance of the Phong render, and the
  report says what was chosen;
- the report's ``auto`` field, the Last Run line, the command line's
  ``--mode auto --tolerance T`` (also for the render target), and the errors
  for a tolerance <= 0.
"""

import math

import numpy as np
import pytest

import bpy
from conftest import error_lines, image_pixels, read_json, run_blender
import scenes

#: Large enough that Auto estimates per face: below about ten times its
#: fixed cost (``auto.ESTIMATE_COST``) in texels or pixels, estimating would
#: cost more than Auto could save, and it takes Phong everywhere.
RES = 1024
RENDER_SIZE = 1024


def corner_colors(me, name):
    buf = np.empty(len(me.loops) * 4, np.float32)
    me.attributes[name].data.foreach_get("color", buf)
    return buf.reshape(-1, 4)[:, :3]


def shade(**kwargs):
    assert bpy.ops.shading_lab.shade(**kwargs) == {"FINISHED"}


@pytest.fixture
def cube(empty_scene):
    obj = scenes.add_cube()
    scenes.add_light("SUN", rotation=(math.radians(35), math.radians(-25), 0), intensity=1.0)
    scenes.add_camera(location=(4, -5, 3), ortho=True)
    bpy.context.view_layer.objects.active = obj
    s = empty_scene.shading_lab
    s.ka, s.kd, s.ks, s.shininess = 0.1, 0.6, 0.5, 40.0
    return obj


@pytest.fixture
def coarse_sphere(empty_scene):
    """A 12 x 6 smooth sphere; n = 200 gives a highlight narrower than its faces."""
    obj = scenes.add_uv_sphere(segments=12, rings=6)
    scenes.add_light("POINT", location=(2.0, -2.5, 3.0), intensity=1.0)
    scenes.add_camera()
    bpy.context.view_layer.objects.active = obj
    s = empty_scene.shading_lab
    s.ka, s.kd, s.ks, s.shininess = 0.1, 0.6, 0.6, 200.0
    return obj


def test_cube_under_a_sun_with_an_ortho_camera_is_all_flat(cube, empty_scene):
    shade(mode="AUTO", target="TEXTURE", tolerance=0.001, resolution=RES, margin=0)
    s = empty_scene.shading_lab
    auto = s.last_auto
    assert auto.startswith("Auto (tol 0.001): faces 6 flat")
    got = image_pixels(f"ShadingLab {cube.name}").copy()
    shade(mode="FLAT", target="TEXTURE", resolution=RES, margin=0)
    np.testing.assert_array_equal(got, image_pixels(f"ShadingLab {cube.name}"))
    assert s.last_auto == ""          # a fixed mode clears the Auto line


def test_sharp_highlight_on_a_coarse_sphere_uses_phong_and_stays_within_tolerance(coarse_sphere, empty_scene):
    tol = 0.02
    shade(mode="AUTO", target="TEXTURE", tolerance=tol, resolution=RES, margin=0)
    auto = image_pixels(f"ShadingLab {coarse_sphere.name}").copy()
    s = empty_scene.shading_lab
    assert "Phong" in s.last_auto
    counts = {name: int(s.last_auto.split(f" {label} (")[0].split()[-1])
              for name, label in (("FLAT", "flat"), ("GOURAUD", "Gouraud"), ("PHONG", "Phong"))}
    assert counts["PHONG"] > 0 and counts["FLAT"] + counts["GOURAUD"] > 0   # mixed, not Phong everywhere
    assert sum(counts.values()) == len(coarse_sphere.data.polygons)
    texels = [int(part.split("(")[1].split()[0]) for part in s.last_auto.split(": faces ")[1].split(", ")]
    shade(mode="PHONG", target="TEXTURE", resolution=RES, margin=0)
    phong = image_pixels(f"ShadingLab {coarse_sphere.name}")
    covered = phong[..., 3] == 1.0
    assert np.array_equal(covered, auto[..., 3] == 1.0)
    err = np.abs(auto[covered, :3] - phong[covered, :3]).max()
    assert err <= tol, err
    assert phong[covered, :3].max() > 0.6   # the highlight is there
    # Texels per method: they add up to the covered texels, and Phong was not needed for all of them.
    assert sum(texels) == np.count_nonzero(covered) and texels[0] + texels[1] > 0


def test_vertex_colour_auto_never_uses_phong_and_stays_within_tolerance_of_gouraud(coarse_sphere, empty_scene):
    tol = 0.05
    me = coarse_sphere.data
    shade(mode="GOURAUD", target="VERTEX_COLORS", attribute_name="G")
    shade(mode="FLAT", target="VERTEX_COLORS", attribute_name="F")
    shade(mode="AUTO", target="VERTEX_COLORS", attribute_name="A", tolerance=tol)
    s = empty_scene.shading_lab
    assert " 0 Phong" in s.last_auto and "texels" not in s.last_auto
    a, g, f = corner_colors(me, "A"), corner_colors(me, "G"), corner_colors(me, "F")
    assert np.abs(a - g).max() <= tol
    face_of_corner = np.empty(len(me.loops), np.int64)
    for poly in me.polygons:
        face_of_corner[poly.loop_start:poly.loop_start + poly.loop_total] = poly.index
    is_flat = np.array([np.array_equal(a[face_of_corner == k], f[face_of_corner == k]) for k in range(len(me.polygons))])
    is_gouraud = np.array([np.array_equal(a[face_of_corner == k], g[face_of_corner == k]) for k in range(len(me.polygons))])
    assert np.all(is_flat | is_gouraud)       # every face is one or the other
    assert is_flat.any() and (is_gouraud & ~is_flat).any()


def render_of(mode, **kwargs):
    shade(mode=mode, target="RENDER", supersample=1, **kwargs)
    return image_pixels("ShadingLab Render").copy()


def test_render_auto_takes_each_pixel_from_one_method_within_tolerance(coarse_sphere, empty_scene, extension):
    tol = 0.05
    empty_scene.render.resolution_x = empty_scene.render.resolution_y = RENDER_SIZE
    empty_scene.render.resolution_percentage = 100
    got = render_of("AUTO", tolerance=tol)
    s = empty_scene.shading_lab
    assert s.last_auto.startswith(f"Auto (tol {tol:g}): faces") and "texels" not in s.last_auto
    counts = {label: int(s.last_auto.split(f" {label}")[0].split()[-1]) for label in ("flat", "Gouraud", "Phong")}
    assert sum(counts.values()) == len(coarse_sphere.data.polygons)
    assert counts["Phong"] > 0 and counts["flat"] + counts["Gouraud"] > 0     # a mix, as for the texture
    renders = {mode: render_of(mode) for mode in ("FLAT", "GOURAUD", "PHONG")}
    covered = renders["PHONG"][..., 3] > 0
    assert np.array_equal(got[..., 3] > 0, covered) and covered.mean() > 0.1
    # Every pixel is that of one of the three renders (one sample per pixel: one face),
    # to the rounding of sums that BLAS adds in another order over other blocks of pixels.
    rtol = extension.lib_shading.tolerances.REORDERED_SUM_RTOL
    same = [np.all(np.isclose(got, r, rtol=rtol, atol=0), axis=2) for r in renders.values()]
    assert np.all(np.logical_or.reduce(same)[covered])
    not_phong = covered & ~same[2]
    assert not_phong.any()
    err = np.abs(got[not_phong, :3] - renders["PHONG"][not_phong, :3]).max()
    assert err <= tol, err


def test_render_auto_over_two_objects_reports_them_together(coarse_sphere, empty_scene):
    cube = scenes.add_cube()
    cube.location = (2.5, 0.0, 0.0)
    empty_scene.render.resolution_x = empty_scene.render.resolution_y = 96
    render_of("AUTO", tolerance=0.05)
    s = empty_scene.shading_lab
    counts = [int(part.split()[0]) for part in s.last_auto.split(": faces ")[1].split(", ")]
    assert sum(counts) == len(coarse_sphere.data.polygons) + len(cube.data.polygons)


def test_the_tolerance_is_one_setting_shared_with_the_analyse_panel(coarse_sphere, empty_scene):
    s = empty_scene.shading_lab
    s.tolerance = 0.03
    shade(mode="AUTO", target="TEXTURE", resolution=64)
    assert s.last_auto.startswith("Auto (tol 0.03)")
    assert not hasattr(empty_scene, "shading_lab_auto_tolerance")
    s.tolerance = 0.0
    with pytest.raises(RuntimeError, match="tolerance must be a number greater than 0"):
        bpy.ops.shading_lab.shade(mode="AUTO", target="TEXTURE")


@pytest.fixture
def scene_file(coarse_sphere, tmp_path):
    path = tmp_path / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    return path


def test_cli_auto_report(scene_file, tmp_path):
    report = tmp_path / "R.json"
    proc = run_blender("--command", "shading_lab", "shade", scene_file, "--mode", "auto", "--tolerance", "0.02",
                       "--target", "texture", "--resolution", "128", "--report", report)
    assert proc.returncode == 0, proc.stderr
    assert "shading_lab: Auto (tol 0.02): faces" in proc.stdout
    data = read_json(report)
    assert data["mode"] == "AUTO" and data["settings"]["tolerance"] == 0.02
    auto = data["auto"]
    assert auto["tolerance"] == 0.02 and auto["target"] == "TEXTURE"
    assert sum(auto["counts"].values()) == auto["faces"] == 72
    assert sum(auto["texels"].values()) == data["pixels"] > 0
    assert auto["reasons"] and auto["reason"] and auto["summary"]
    # Vertex colours: faces only.
    proc = run_blender("--command", "shading_lab", "shade", scene_file, "--mode", "auto", "--tolerance", "0.02",
                       "--report", report)
    assert proc.returncode == 0, proc.stderr
    auto = read_json(report)["auto"]
    assert auto["counts"]["PHONG"] == 0 and auto["texels"] == {}
    # The render target: faces only (no texel counts), the target named.
    proc = run_blender("--command", "shading_lab", "shade", scene_file, "--mode", "auto", "--tolerance", "0.02",
                       "--target", "render", "--report", report)
    assert proc.returncode == 0, proc.stderr
    data = read_json(report)
    assert data["auto"]["target"] == "RENDER" and data["auto"]["texels"] == {} and data["pixels"] > 0
    assert sum(data["auto"]["counts"].values()) == data["auto"]["faces"] == 72
    # A fixed mode: no auto field.
    proc = run_blender("--command", "shading_lab", "shade", scene_file, "--mode", "gouraud", "--report", report)
    assert proc.returncode == 0, proc.stderr
    assert read_json(report)["auto"] is None


@pytest.mark.parametrize("args, pattern", [
    (["--tolerance", "0"], "tolerance must be a number greater than 0"),
    (["--tolerance", "-0.01"], "tolerance must be a number greater than 0"),
    (["--tolerance", "nan"], "tolerance must be a number greater than 0"),
])
def test_cli_bad_auto_input_is_one_error_line(scene_file, tmp_path, args, pattern):
    proc = run_blender("--command", "shading_lab", "shade", scene_file, "--mode", "auto", *args,
                       "--report", tmp_path / "R.json")
    assert proc.returncode == 1, (proc.stdout, proc.stderr)
    lines = error_lines(proc.stderr)
    assert len(lines) == 1 and pattern in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "R.json").exists()

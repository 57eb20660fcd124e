"""The texture target in Blender, through the installed extension.

The test finds each sample texel's UV triangle itself (from Blender's own
loop triangles and UV map), interpolates, and evaluates the model with the
independent reference.
"""

import numpy as np
import pytest

import bpy
from mathutils import Vector
from conftest import error_lines, image_pixels, read_attribute, run_blender
import reference
import scenes

RES = 256
SAMPLES = 400
RNG = np.random.default_rng(7)


def uv_triangles(me):
    me.calc_loop_triangles()
    uv = np.empty(len(me.loops) * 2, np.float32)
    me.uv_layers.active.uv.foreach_get("vector", uv)
    uv = uv.reshape(-1, 2).astype(np.float64)
    tris = np.array([t.loops[:] for t in me.loop_triangles])
    return uv, tris


def locate(uv, tris, points):
    """For texel centres ``points (k, 2)``: the last containing triangle and
    its barycentrics (plain dense search)."""
    a, b, c = uv[tris[:, 0]], uv[tris[:, 1]], uv[tris[:, 2]]
    out_t, out_bc = [], []
    for p in points:
        v0, v1, v2 = b - a, c - a, p - a
        den = v0[:, 0] * v1[:, 1] - v1[:, 0] * v0[:, 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            l1 = (v2[:, 0] * v1[:, 1] - v1[:, 0] * v2[:, 1]) / den
            l2 = (v0[:, 0] * v2[:, 1] - v2[:, 0] * v0[:, 1]) / den
        l0 = 1 - l1 - l2
        inside = np.nonzero((l0 >= -1e-9) & (l1 >= -1e-9) & (l2 >= -1e-9) & (np.abs(den) > 0))[0]
        if len(inside) == 0:
            out_t.append(-1)
            out_bc.append((0, 0, 0))
            continue
        t = inside[-1]
        out_t.append(t)
        out_bc.append((l0[t], l1[t], l2[t]))
    return np.array(out_t), np.array(out_bc)


def sample_texels(pixels, k):
    covered = np.argwhere(pixels[..., 3] == 1.0)
    pick = covered[RNG.choice(len(covered), size=min(k, len(covered)), replace=False)]
    centres = (pick[:, ::-1] + 0.5) / RES  # (j, i) -> (u, v)
    return pick, centres


@pytest.fixture
def sphere(empty_scene):
    obj = scenes.sphere_scene()
    s = empty_scene.shading_lab
    s.ka, s.kd, s.ks, s.shininess = 0.1, 0.6, 0.5, 30.0
    return obj


def test_phong_bake_matches_independent_evaluation(sphere, empty_scene):
    assert bpy.ops.shading_lab.shade(mode="PHONG", target="TEXTURE", resolution=RES, margin=0) == {"FINISHED"}
    px = image_pixels(f"ShadingLab {sphere.name}")
    me = sphere.data
    uv, tris = uv_triangles(me)
    pick, centres = sample_texels(px, SAMPLES)
    tri, bc = locate(uv, tris, centres)
    ok = tri >= 0
    assert ok.mean() > 0.99
    dg = bpy.context.evaluated_depsgraph_get()
    lights, viewer = reference.lights_of(empty_scene, dg), reference.viewer_of(empty_scene, dg)
    mw = sphere.matrix_world
    nmat = mw.to_3x3().inverted().transposed()
    normals = me.corner_normals
    errs = []
    for (j, i), t, w in zip(pick[ok], tri[ok], bc[ok]):
        loops = tris[t]
        p = sum((me.vertices[me.loops[li].vertex_index].co * float(wk) for li, wk in zip(loops, w)), Vector())
        n = sum((normals[li].vector * float(wk) for li, wk in zip(loops, w)), Vector())
        want = reference.evaluate(mw @ p, (nmat @ n).normalized(), lights, viewer, empty_scene.shading_lab)
        errs.append(np.abs(px[j, i, :3] - np.array(want)).max())
    assert max(errs) < 1e-4, max(errs)
    assert px[..., :3].max() > 0.8  # the highlight is in the image


def test_gouraud_bake_agrees_with_vertex_colours(sphere, empty_scene):
    bpy.ops.shading_lab.shade(mode="GOURAUD", target="VERTEX_COLORS")
    corner = read_attribute(sphere.data)[:, :3]
    bpy.ops.shading_lab.shade(mode="GOURAUD", target="TEXTURE", resolution=RES, margin=0)
    px = image_pixels(f"ShadingLab {sphere.name}")
    uv, tris = uv_triangles(sphere.data)
    pick, centres = sample_texels(px, SAMPLES)
    tri, bc = locate(uv, tris, centres)
    ok = tri >= 0
    want = np.einsum("kj,kjc->kc", bc[ok], corner[tris[tri[ok]]])
    got = px[pick[ok, 0], pick[ok, 1], :3]
    np.testing.assert_allclose(got, want, atol=1e-5)


def test_flat_bake_is_the_face_colour(sphere, empty_scene):
    bpy.ops.shading_lab.shade(mode="FLAT", target="VERTEX_COLORS")
    corner = read_attribute(sphere.data)[:, :3]
    bpy.ops.shading_lab.shade(mode="FLAT", target="TEXTURE", resolution=RES, margin=0)
    px = image_pixels(f"ShadingLab {sphere.name}")
    uv, tris = uv_triangles(sphere.data)
    pick, centres = sample_texels(px, SAMPLES)
    tri, _bc = locate(uv, tris, centres)
    ok = tri >= 0
    np.testing.assert_allclose(px[pick[ok, 0], pick[ok, 1], :3], corner[tris[tri[ok], 0]], atol=1e-6)


def test_file_rows_are_top_down_and_pixels_bottom_up(sphere, empty_scene, tmp_path):
    """A one-triangle mesh covering the lower-left half of UV space: the
    bottom row of Image.pixels is covered, the top row of the file is
    the image's top row."""
    import OpenImageIO as oiio

    blend = tmp_path / "tri.blend"
    me = bpy.data.meshes.new("Tri")
    me.from_pydata([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [], [(0, 1, 2)])
    uv = me.uv_layers.new(name="UVMap")
    uv.uv.foreach_set("vector", [0.0, 0.0, 1.0, 0.0, 0.0, 1.0])
    obj = bpy.data.objects.new("Tri", me)
    empty_scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.wm.save_as_mainfile(filepath=str(blend), copy=True)
    n = 8
    out = tmp_path / "tri.exr"
    proc = run_blender("--command", "shading_lab", "shade", blend, "--object", "Tri", "--target", "texture",
                       "--resolution", n, "--margin", 0, "--ks", 0, "--output", out)
    assert proc.returncode == 0, proc.stderr
    file_px = oiio.ImageBuf(str(out)).get_pixels(oiio.FLOAT).reshape(n, n, 4)
    # Texel (i, j) centre ((i+.5)/n, (j+.5)/n) is strictly inside u + v < 1 iff
    # i + j < n - 1, and outside iff i + j > n - 1. Centres on the diagonal edge
    # (i + j = n - 1) are decided by the top-left rule: all alike.
    i, j = np.meshgrid(np.arange(n), np.arange(n))  # j = row from the bottom
    alpha_bottom_up = file_px[::-1, :, 3]
    np.testing.assert_array_equal(alpha_bottom_up[i + j < n - 1], 1.0)
    np.testing.assert_array_equal(alpha_bottom_up[i + j > n - 1], 0.0)
    assert len(np.unique(alpha_bottom_up[i + j == n - 1])) == 1
    assert file_px[-1, 0, 3] == 1.0 and file_px[0, -1, 3] == 0.0  # file row 0 = top


def test_no_uv_map_is_a_clear_error(empty_scene):
    me = bpy.data.meshes.new("NoUV")
    me.from_pydata([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [], [(0, 1, 2)])
    obj = bpy.data.objects.new("NoUV", me)
    empty_scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    with pytest.raises(RuntimeError, match="no UV map.*Smart UV Project"):
        bpy.ops.shading_lab.shade(mode="PHONG", target="TEXTURE", ks=0.0)
    assert not [i for i in bpy.data.images if i.name.startswith("ShadingLab")]


@pytest.mark.parametrize("resolution", [0, 16385])
def test_bad_resolution_is_rejected(sphere, resolution):
    with pytest.raises(RuntimeError, match="resolution must be a whole number from 1 to 16384"):
        bpy.ops.shading_lab.shade(mode="PHONG", target="TEXTURE", resolution=resolution)


def test_foreign_image_is_left_alone(sphere):
    img = bpy.data.images.new(f"ShadingLab {sphere.name}", 4, 4)
    before = np.empty(64, np.float32)
    img.pixels.foreach_get(before)
    with pytest.raises(RuntimeError, match="not made by Shading Lab"):
        bpy.ops.shading_lab.shade(mode="PHONG", target="TEXTURE", resolution=16)
    after = np.empty(64, np.float32)
    img.pixels.foreach_get(after)
    np.testing.assert_array_equal(before, after)


def test_cli_texture_png_and_bad_output(sphere, tmp_path):
    blend = tmp_path / "s.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend), copy=True)
    png = tmp_path / "s.png"
    proc = run_blender("--command", "shading_lab", "shade", blend, "--mode", "phong", "--target", "texture",
                       "--resolution", 64, "--output", png, "--report", tmp_path / "r.json")
    assert proc.returncode == 0, proc.stderr
    assert png.exists()
    bad = run_blender("--command", "shading_lab", "shade", blend, "--mode", "phong", "--target", "texture",
                      "--output", tmp_path / "s.jpg")
    assert bad.returncode == 1 and len(error_lines(bad.stderr)) == 1
    assert not (tmp_path / "s.jpg").exists()


# --------------------------------------------------------------------------- the pixels are kept
# A generated image's pixels live only in memory: they survive saving, and an
# undo then redo, only when the image is packed. The tests compare with the
# pixels right after the shade, and (for the command line) with the file the
# same run wrote, read back with OpenImageIO.

def _reopen(path):
    bpy.ops.wm.open_mainfile(filepath=str(path))
    return image_pixels("ShadingLab Sphere")


def test_image_survives_undo_and_redo(sphere, empty_scene):
    bpy.ops.ed.undo_push(message="before shade")
    assert bpy.ops.shading_lab.shade("EXEC_DEFAULT", True, mode="PHONG", target="TEXTURE",
                                     resolution=RES, margin=2) == {"FINISHED"}
    shaded = image_pixels("ShadingLab Sphere").copy()
    assert shaded[..., 3].mean() > 0.5 and np.ptp(shaded[..., :3]) > 0.3
    assert bpy.ops.ed.undo() == {"FINISHED"}
    assert "ShadingLab Sphere" not in bpy.data.images
    assert bpy.ops.ed.redo() == {"FINISHED"}
    np.testing.assert_array_equal(image_pixels("ShadingLab Sphere"), shaded)


def test_image_survives_saving_after_a_python_shade(sphere, extension, tmp_path):
    # A batch script that calls the plain function (no operator) and saves.
    shade = __import__(f"{extension.__name__}.addon.shade", fromlist=["shade"])
    scene = bpy.context.scene
    params = scene.shading_lab.to_params().with_overrides(mode="PHONG", target="TEXTURE", resolution=RES, margin=2)
    shade.shade_object(bpy.context, sphere, params)
    shaded = image_pixels("ShadingLab Sphere").copy()
    path = tmp_path / "saved.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    np.testing.assert_array_equal(_reopen(path), shaded)


def test_cli_saved_scene_holds_the_texture_it_wrote(sphere, tmp_path):
    import OpenImageIO as oiio

    blend, exr, saved = tmp_path / "s.blend", tmp_path / "t.exr", tmp_path / "out.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend), copy=True)
    proc = run_blender("--command", "shading_lab", "shade", blend, "--mode", "phong", "--target", "texture",
                       "--resolution", RES, "--margin", 2, "--output", exr, "--save", saved)
    assert proc.returncode == 0, proc.stderr
    top_down = np.asarray(oiio.ImageBuf(str(exr)).get_pixels(oiio.FLOAT), dtype=np.float32)
    stored = _reopen(saved)
    assert stored[..., 3].mean() > 0.5
    np.testing.assert_array_equal(stored, top_down[::-1])


# --------------------------------------------------------------------------- the Shade button's run
# From the UI, the Shade operator runs a texture or render modally: the
# bake goes to a worker thread (shade.ShadeJob), the timer polls it and Esc
# cancels. Background mode has no event loop, so the tests drive the job as
# the timer does.

def _job_module(extension):
    return __import__(f"{extension.__name__}.addon.shade", fromlist=["shade"])


@pytest.mark.parametrize("target", ["TEXTURE", "RENDER"])
def test_a_job_in_a_worker_thread_gives_the_inline_result(sphere, extension, empty_scene, target):
    shade = _job_module(extension)
    empty_scene.render.resolution_x, empty_scene.render.resolution_y = 64, 48
    params = empty_scene.shading_lab.to_params().with_overrides(mode="PHONG", target=target, resolution=RES,
                                                                margin=2)
    name = "ShadingLab Sphere" if target == "TEXTURE" else "ShadingLab Render"
    inline = shade.shade_object(bpy.context, sphere, params)
    want = image_pixels(name).copy()
    bpy.data.images.remove(bpy.data.images[name])
    job = shade.ShadeJob(bpy.context, sphere, params)
    assert not job.done                                   # the worker has the bake
    result = job.wait()
    assert job.done and 0.9 <= job.fraction <= 1.0
    np.testing.assert_array_equal(image_pixels(name), want)
    assert result.pixels == inline.pixels and result.output == name


@pytest.mark.parametrize("target", ["TEXTURE", "RENDER"])
def test_cancelling_a_job_changes_nothing(sphere, extension, empty_scene, target):
    shade = _job_module(extension)
    empty_scene.render.resolution_x, empty_scene.render.resolution_y = 1920, 1080
    params = empty_scene.shading_lab.to_params().with_overrides(mode="PHONG", target=target, resolution=4096)
    images_before = sorted(i.name for i in bpy.data.images)
    job = shade.ShadeJob(bpy.context, sphere, params)
    job.cancel()
    with pytest.raises(shade.ShadingError, match="cancelled"):
        job.wait()
    assert sorted(i.name for i in bpy.data.images) == images_before
    assert empty_scene.shading_lab.last_object == ""      # no run was recorded


def test_a_job_reports_bad_input_before_starting(extension, empty_scene):
    shade = _job_module(extension)
    me = bpy.data.meshes.new("NoUV")
    me.from_pydata([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [], [(0, 1, 2)])
    obj = bpy.data.objects.new("NoUV", me)
    empty_scene.collection.objects.link(obj)
    params = empty_scene.shading_lab.to_params().with_overrides(mode="PHONG", target="TEXTURE", ks=0.0)
    with pytest.raises(shade.ShadingError, match="no UV map"):
        shade.ShadeJob(bpy.context, obj, params)            # the read finds it: no worker starts


def test_invoke_in_background_runs_at_once(sphere, empty_scene):
    # No window, no event loop: the button's modal run falls back to execute.
    assert bpy.ops.shading_lab.shade("INVOKE_DEFAULT", mode="PHONG", target="TEXTURE", resolution=32) == {"FINISHED"}
    assert image_pixels("ShadingLab Sphere")[..., 3].max() == 1.0


def test_the_mesh_read_is_let_go_before_blenders_copy_of_the_image(extension, empty_scene):
    # On a dense mesh the mesh read and the two images (ours, Blender's
    # copy) at once would be the shade's peak: the report's measured steps
    # show the resident set fall, before the write, by the mesh's largest
    # array (the UV map per corner: above the 32 MB from which the C
    # allocator maps blocks and so gives them back when freed).
    import math
    import os
    import sys

    from conftest import ROOT

    sys.path.insert(0, os.path.join(ROOT, "benchmarks"))
    import _scene

    me = _scene.uv_sphere_mesh(1000, 751)                                  # 1,500,000 triangles
    obj = bpy.data.objects.new("Sphere", me)
    empty_scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    _scene.add_point_light_and_camera(empty_scene, (2.0, -2.0, 3.0), (0.0, -4.0, 0.0), (math.radians(90), 0.0, 0.0))
    shade = __import__(extension.__name__ + ".addon.shade", fromlist=["shade"])
    params = empty_scene.shading_lab.to_params().with_overrides(mode="PHONG", target="TEXTURE", resolution=2048)
    result = shade.shade_object(bpy.context, obj, params.validate())
    steps = result.memory.get("measured")
    if not steps:
        pytest.skip("the resident memory is not known on this system")
    assert list(steps) == ["start", "mesh read", "baked", "mesh let go", "image written"]
    peaks = [s["peak"] for s in steps.values()]
    assert peaks == sorted(peaks) and all(s["peak"] >= s["resident"] > 0 for s in steps.values())
    largest = 16 * len(me.loops)                      # float64 UV per corner
    assert largest > 32 << 20
    drop = steps["baked"]["resident"] - steps["mesh let go"]["resident"]
    assert drop > 0.8 * largest, (drop / 2**20, largest / 2**20)

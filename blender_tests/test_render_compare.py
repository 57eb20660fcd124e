"""The render target against real Cycles (and one Eevee) renders of the node
reference material, and the compare command.

Matching the pixel filter: Cycles jitters its samples over each pixel's
footprint (box filter of 1 px here), ours takes the pixel centre (s = 1). On
pixels whose footprint lies on one smooth surface the two agree to second
order; on silhouettes and (FLAT) face edges they cannot agree pixel by pixel
without very many samples. So, as docs/compare.md explains, the thresholds
apply to the *interior* object pixels: footprint on one object (FLAT: one
face), eroded by one pixel. ``test_filter_choice_measured`` records both.
"""

import json
import math
import os

import numpy as np
import pytest

import bpy
from conftest import error_lines, run_blender
import scenes

THRESH = 0.016
#: The pixel-filter match chosen in docs/compare.md: ours s x s box, Cycles box 1 px with SPP samples.
SS, SPP = 4, 64


@pytest.fixture
def mods(extension):
    import importlib

    for name in ("render", "compare", "images", "reference_material"):
        importlib.import_module(f"{extension.__name__}.addon.{name}")
    return extension.addon


def _size(scene, w, h):
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = w, h, 100


def _ours(mods, context, **overrides):
    overrides.setdefault("supersample", SS)
    params = context.scene.shading_lab.to_params().with_overrides(target="RENDER", **overrides).validate()
    res, camera, objs, lights, *_ = mods.render.render_arrays(context, params)
    res.edges = mods.compare.edge_mask(objs, camera, params.mode, params.normals)
    return res, params


def _check(mods, res, ref, mode, limit=0.01):
    mask = mods.compare.compared_mask(res, ref, mode, res.edges)
    m = mods.compare.compare_arrays(res.rgba, ref, mask)
    assert m["pixels"] > 300, m
    # Cross-check OpenImageIO's numbers with numpy.
    err = np.abs(res.rgba[..., :3] - ref[..., :3]).max(axis=2)[mask]
    assert m["fraction_over"] == pytest.approx(np.mean(err > THRESH), abs=1e-9)
    assert m["fraction_over"] <= limit, m
    return m


def _suzanne_scene():
    bpy.ops.mesh.primitive_monkey_add(location=(0, 0, 0))
    suz = bpy.context.active_object
    suz.name = "Suzanne"
    mod = suz.modifiers.new("Subdivision", "SUBSURF")
    mod.levels = mod.render_levels = 2
    for poly in suz.data.polygons:
        poly.use_smooth = True
    scenes.add_light("POINT", name="Key", location=(2.5, -3.0, 2.5), intensity=0.9, color=(1.0, 0.9, 0.8))
    scenes.add_light("POINT", name="Fill", location=(-3.0, -1.5, 1.0), intensity=0.4, color=(0.6, 0.7, 1.0))
    scenes.add_camera(location=(0.5, -4.5, 1.2))
    bpy.context.view_layer.objects.active = suz
    return suz


def test_phong_sphere_matches_cycles_node_reference(mods, empty_scene):
    scenes.sphere_scene()
    _size(empty_scene, 128, 128)
    s = empty_scene.shading_lab
    s.ka, s.kd, s.ks, s.shininess = 0.1, 0.7, 0.5, 32.0
    s.base_color = (0.9, 0.5, 0.3)
    res, params = _ours(mods, bpy.context, mode="PHONG")
    ref, secs = mods.compare.engine_render(bpy.context, params, "cycles", "FORMULA", samples=SPP)
    m = _check(mods, res, ref, "PHONG")
    # The user's scene is left as it was.
    assert bpy.data.objects["Sphere"].material_slots[:] == [] or \
        all(sl.material is None for sl in bpy.data.objects["Sphere"].material_slots)
    assert not [mt for mt in bpy.data.materials if mt.name.startswith("ShadingLab Reference")]
    print("phong sphere vs cycles", m)


def test_phong_subdivided_suzanne_two_lights_matches_cycles(mods, empty_scene):
    _suzanne_scene()
    _size(empty_scene, 128, 128)
    s = empty_scene.shading_lab
    s.ka, s.kd, s.ks, s.shininess = 0.05, 0.6, 0.4, 20.0
    res, params = _ours(mods, bpy.context, mode="PHONG")
    assert res.triangles > 7000
    ref, _ = mods.compare.engine_render(bpy.context, params, "cycles", "FORMULA", samples=SPP)
    m = _check(mods, res, ref, "PHONG")
    assert len(bpy.data.objects["Suzanne"].modifiers) == 1
    print("phong suzanne vs cycles", m)


def test_flat_matches_cycles_flat_shaded_node_reference(mods, empty_scene):
    _suzanne_scene()
    bpy.data.objects["Suzanne"].modifiers.clear()
    _size(empty_scene, 192, 192)
    res, params = _ours(mods, bpy.context, mode="FLAT")
    ref, _ = mods.compare.engine_render(bpy.context, params, "cycles", "FORMULA", samples=SPP)
    m = _check(mods, res, ref, "FLAT")
    # The smooth shading of the user's mesh is untouched.
    suz = bpy.data.objects["Suzanne"]
    assert all(p.use_smooth for p in suz.data.polygons) and suz.data.name == "Suzanne"
    assert not [a for a in suz.data.attributes if a.name.startswith("shading_lab")]
    assert not [me for me in bpy.data.meshes if me.name.startswith("ShadingLab Reference")]
    print("flat suzanne vs cycles", m)


def test_physical_diffuse_matches_cycles_diffuse_bsdf(mods, empty_scene):
    """Sun (strength 3) and point light (1000 W) at radius 0, no bounces, convex
    sphere: RMSE over object pixels <= 1% of the object's mean value. Factors
    that pass: Sun S/pi, point P/(4 pi^2 d^2) (spec 2)."""
    scenes.add_uv_sphere(segments=64, rings=32)
    scenes.add_light("POINT", location=(2.0, -2.5, 3.0), energy=1000.0, color=(1.0, 0.9, 0.8))
    scenes.add_light("SUN", rotation=(math.radians(40), math.radians(-30), 0), energy=3.0, color=(0.7, 0.8, 1.0))
    scenes.add_camera()
    bpy.data.lights["Point"].shadow_soft_size = 0.25
    _size(empty_scene, 96, 96)
    s = empty_scene.shading_lab
    s.units, s.ka, s.ks, s.kd, s.base_color = "PHYSICAL", 0.0, 0.0, 0.8, (0.9, 0.6, 0.4)
    res, params = _ours(mods, bpy.context, mode="PHONG")
    ref, _ = mods.compare.engine_render(bpy.context, params, "cycles", "PHYSICAL", samples=SPP)
    mask = mods.compare.compared_mask(res, ref, "PHONG", res.edges)
    m = mods.compare.compare_arrays(res.rgba, ref, mask)
    scale = float(ref[..., :3][mask].mean())
    print("physical vs cycles diffuse", m, "mean", scale)
    assert m["rmse"] <= 0.01 * scale, (m, scale)
    assert bpy.data.lights["Point"].shadow_soft_size == pytest.approx(0.25)   # restored


def _grazing_floor_scene():
    bpy.ops.mesh.primitive_plane_add(size=2.0)
    floor = bpy.context.active_object
    floor.name = "Floor"
    floor.scale = (2.0, 20.0, 1.0)
    floor.location = (0, 18.0, 0)
    scenes.add_light("POINT", location=(0.3, 2.0, 0.4), intensity=1.0)
    scenes.add_camera(location=(0, -1, 0.6), look_at=(0, 6, 0))
    bpy.context.view_layer.objects.active = floor
    return floor


def test_perspective_correct_vs_affine_on_a_grazing_plane(mods, empty_scene):
    _grazing_floor_scene()
    _size(empty_scene, 96, 72)
    s = empty_scene.shading_lab
    s.ka, s.kd, s.ks = 0.0, 1.0, 0.0
    persp, params = _ours(mods, bpy.context, mode="PHONG")
    affine, _ = _ours(mods, bpy.context, mode="PHONG", interpolation="AFFINE")
    ref, _ = mods.compare.engine_render(bpy.context, params, "cycles", "FORMULA", samples=SPP)
    mask = mods.compare.compared_mask(persp, ref, "PHONG", persp.edges)
    mp = mods.compare.compare_arrays(persp.rgba, ref, mask)
    ma = mods.compare.compare_arrays(affine.rgba, ref, mask)
    print(f"grazing plane vs Cycles: perspective-correct RMSE {mp['rmse']:.2e} max {mp['max_error']:.2e}; "
          f"affine RMSE {ma['rmse']:.3f} max {ma['max_error']:.3f}")
    assert mp["rmse"] < 1e-3
    assert ma["max_error"] > 0.05 and ma["rmse"] > 20 * mp["rmse"]


def test_phong_matches_eevee_on_one_small_image(mods, empty_scene):
    scenes.sphere_scene()
    _size(empty_scene, 64, 64)
    res, params = _ours(mods, bpy.context, mode="PHONG")
    ref, secs = mods.compare.engine_render(bpy.context, params, "eevee", "FORMULA", samples=4)
    m = _check(mods, res, ref, "PHONG")
    print(f"phong sphere vs Eevee ({secs:.1f} s)", m)


def test_render_target_cli_writes_exr_and_png_top_row_first(mods, empty_scene, tmp_path):
    scenes.sphere_scene()
    _size(empty_scene, 40, 30)
    scene_file = tmp_path / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(scene_file), copy=True)
    exr, png, report = tmp_path / "r.exr", tmp_path / "r.png", tmp_path / "REPORT.json"
    for out in (exr, png):
        proc = run_blender("--command", "shading_lab", "shade", scene_file, "--target", "render", "--mode", "phong",
                           "--output", out, "--report", report)
        assert proc.returncode == 0, proc.stderr
    data = json.loads(report.read_text())
    assert data["target"] == "RENDER" and data["pixels"] == 40 * 30
    # The report says what was drawn, at what size, besides the shared settings.
    meshes = sorted(o.name for o in bpy.context.scene.objects if o.type == "MESH")
    assert sorted(data["settings"]["objects"]) == meshes and data["settings"]["size"] == [40, 30]
    assert data["settings"]["mode"] == "PHONG"
    a = mods.images.read_rgba(str(exr))
    assert a.shape == (30, 40, 4)
    # Our own render, bottom-up, equals the file read back bottom-up.
    res, _ = _ours(mods, bpy.context, mode="PHONG", supersample=1)
    np.testing.assert_allclose(a, res.rgba, atol=1e-6)
    p = mods.images.read_rgba(str(png))
    lin = mods.images.srgb_decode(p[..., :3])
    full = res.rgba[..., 3] == 1
    np.testing.assert_allclose(lin[full], np.clip(res.rgba[..., :3][full], 0, 1), atol=2e-4)
    # Bad input leaves nothing behind.
    proc = run_blender("--command", "shading_lab", "shade", scene_file, "--target", "render",
                       "--output", tmp_path / "x.jpg")
    assert proc.returncode == 1 and len(error_lines(proc.stderr)) == 1
    assert not (tmp_path / "x.jpg").exists()


def test_compare_command_writes_sheet_heat_maps_and_json(mods, empty_scene, tmp_path):
    scenes.sphere_scene()
    _size(empty_scene, 48, 48)
    scene_file = tmp_path / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(scene_file), copy=True)
    out = tmp_path / "cmp"
    proc = run_blender("--command", "shading_lab", "compare", scene_file, "--engines", "cycles",
                       "--modes", "flat,phong", "--output", out)
    assert proc.returncode == 0, proc.stderr
    data = json.loads((out / "compare.json").read_text())
    for mode in ("FLAT", "PHONG"):
        m = data["modes"][mode]["cycles"]
        assert {"rmse", "psnr", "max_error", "fraction_over", "pixels", "all_pixels"} <= set(m)
        assert m["fraction_over"] <= 0.01, m
        assert (out / f"diff_cycles_{mode.lower()}.png").is_file()
        assert (out / f"ours_{mode.lower()}.exr").is_file() and (out / f"cycles_{mode.lower()}.exr").is_file()
    assert all(r["seconds"] > 0 for r in data["renders"]) and len(data["renders"]) == 4
    sheet = mods.images.read_rgba(str(out / "sheet.png"))
    assert sheet.shape[1] > 3 * 48 and sheet.shape[0] > 2 * 48
    proc = run_blender("--command", "shading_lab", "compare", scene_file, "--engines", "prman", "--output", out)
    assert proc.returncode == 1 and "unknown engine" in error_lines(proc.stderr)[0]

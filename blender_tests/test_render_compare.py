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

    for name in ("render", "compare", "images", "reference_material", "sheet", "shade"):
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


def test_flat_highlight_is_evaluated_at_the_face_centre_in_both(mods, empty_scene):
    """FLAT on a coarse sphere with a sharp highlight: the reference's V runs from the face centre to the
    camera, as ours (spec 5), so a face under the highlight has one colour in both: the interior pixels
    agree to float rounding (measured 3e-7; a per-pixel V in the reference left 5e-3 here)."""
    scenes.sphere_scene(segments=12, rings=6)
    _size(empty_scene, 160, 160)
    s = empty_scene.shading_lab
    s.ka, s.kd, s.ks, s.shininess = 0.1, 0.6, 0.6, 40.0
    res, params = _ours(mods, bpy.context, mode="FLAT")
    ref, _ = mods.compare.engine_render(bpy.context, params, "cycles", "FORMULA", samples=16)
    m = _check(mods, res, ref, "FLAT", limit=0.0)
    assert m["max_error"] < 1e-4, m
    print("flat highlight vs cycles", m)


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


def _sheet_pixels(mods, path):
    """The sheet PNG as (H, W, 4) float, row 0 at the top, as the layout boxes count rows."""
    return mods.images.read_rgba(str(path))[::-1]


def _check_sheet(mods, px, layout):
    """Every text box holds drawn text; everything outside the boxes is the background."""
    H, W = px.shape[:2]
    assert layout["size"] == [W, H]
    bg = np.round(np.array(mods.sheet.BACKGROUND[:3]) * 255) / 255
    is_bg = np.all(np.abs(px[..., :3] - bg) < 0.5 / 255, axis=2)
    covered = np.zeros((H, W), bool)
    boxes = [t["box"] for t in layout["texts"]] + list(layout["tiles"].values()) + [layout["colour_bar"]]
    for x, y, w, h in boxes:
        assert 0 <= x and 0 <= y and x + w <= W and y + h <= H, (x, y, w, h, W, H)
        covered[y:y + h, x:x + w] = True
    for t in layout["texts"]:
        x, y, w, h = t["box"]
        ink = ~is_bg[y:y + h, x:x + w]
        assert ink.any(), t
        # The text spans its box: ink near both ends (not a stub or a white bar).
        cols = np.flatnonzero(ink.any(axis=0))
        assert cols[0] <= 6 and cols[-1] >= w - 8, (t, cols[0], cols[-1])
        assert ink.mean() < 0.6, t                      # glyphs, not a filled bar
    assert is_bg[~covered].all(), np.argwhere(~is_bg & ~covered)[:5]
    # No two text boxes overlap, and no text box overlaps a tile.
    tboxes = [t["box"] for t in layout["texts"]]
    for i, a in enumerate(tboxes):
        for b in tboxes[i + 1:] + list(layout["tiles"].values()):
            assert a[0] + a[2] <= b[0] or b[0] + b[2] <= a[0] or a[1] + a[3] <= b[1] or b[1] + b[3] <= a[1], (a, b)


@pytest.mark.parametrize("tile", [(60, 100), (900, 1600)])
def test_sheet_layout_tiles_where_they_should_be_and_text_in_every_box(mods, empty_scene, tmp_path, tile):
    """Synthetic tiles of known colours: each lands in its box (scaled, aspect kept), the labels and
    figures are drawn in their boxes at the same size whatever the tile size, and the sheet stays within
    about MAX_WIDTH for five large columns."""
    h0, w0 = tile
    rng = np.random.default_rng(1)
    colours = rng.uniform(0.3, 1.0, (3, 5, 3))
    rows = []
    for r in range(3):
        cells = []
        for c in range(5):
            img = np.ones((h0, w0, 4), np.float32)
            img[..., :3] = colours[r, c]
            figures = [f"over 0.016: {r}.{c}0 %", "RMSE 0.0012   max 0.034", "seconds: Shading Lab 1.0"] \
                if c in (2, 4) else []
            cells.append(mods.sheet.Cell(img, figures))
        rows.append((["Flat", "Gouraud", "Phong"][r], cells))
    heads = ["Shading Lab", "Cycles", "difference (Cycles)", "Eevee", "difference (Eevee)"]
    title = ["Shading Lab against Cycles and Eevee", ["Ka 0.1, Kd 0.7", "Blender " + bpy.app.version_string]]
    path = tmp_path / "sheet.png"
    layout = mods.sheet.compose(str(path), title, heads, rows, mods.compare.colour_bar())
    px = _sheet_pixels(mods, path)
    _check_sheet(mods, px, layout)
    W, H = layout["size"]
    assert W <= mods.sheet.MAX_WIDTH
    boxes = layout["tiles"]
    tw, th = boxes["0,0"][2:]
    assert abs(tw / th - w0 / h0) < 0.02
    if w0 < mods.sheet.MIN_TILE_WIDTH:
        assert tw % w0 == 0 and tw >= mods.sheet.MIN_TILE_WIDTH - w0    # enlarged by whole pixels
    else:
        assert W >= 0.9 * mods.sheet.MAX_WIDTH and tw < w0              # shrunk to fit
    for r in range(3):
        for c in range(5):
            x, y, w, h = boxes[f"{r},{c}"]
            assert (w, h) == (tw, th)
            inside = px[y:y + h, x:x + w, :3]
            np.testing.assert_allclose(inside, np.broadcast_to(colours[r, c], inside.shape), atol=1.5 / 255)
            if c:   # columns left to right, rows top to bottom
                assert x > boxes[f"{r},{c - 1}"][0] + tw
            if r:
                assert y > boxes[f"{r - 1},{c}"][1] + th
    # Labels: every head, row head and figure is there, at a fixed font size (same box height for any tile).
    texts = {t["text"]: t for t in layout["texts"]}
    for label in heads + ["Flat", "Gouraud", "Phong", "over 0.016: 2.40 %", "≥ 0.064", "0.032"]:
        assert label in texts, label
    assert texts["RMSE 0.0012   max 0.034"]["box"][3] == texts["over 0.016: 1.20 %"]["box"][3] >= 18
    # Figures sit under their difference tile, heads over their column.
    fx, fy = texts["over 0.016: 1.40 %"]["box"][:2]
    assert fx == boxes["1,4"][0] - 2 and fy >= boxes["1,4"][1] + th
    assert texts["Eevee"]["box"][0] == boxes["0,3"][0] - 2 and texts["Eevee"]["box"][1] < boxes["0,3"][1]


def test_compare_command_writes_sheet_heat_maps_and_json(mods, empty_scene, tmp_path):
    scenes.sphere_scene()
    _size(empty_scene, 48, 48)
    scene_file = tmp_path / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(scene_file), copy=True)
    out = tmp_path / "cmp"
    proc = run_blender("--command", "shading_lab", "compare", scene_file, "--engines", "cycles",
                       "--modes", "flat,phong", "--size", "40x30", "--output", out)
    assert proc.returncode == 0, proc.stderr
    assert "comparing at 40x30 px (--size)" in proc.stderr
    data = json.loads((out / "compare.json").read_text())
    assert data["size"] == [40, 30] and data["scene_size"] == [48, 48]
    objects = None
    for mode in ("FLAT", "PHONG"):
        m = data["modes"][mode]["cycles"]
        assert {"rmse", "psnr", "max_error", "fraction_over", "pixels", "all_pixels"} <= set(m)
        assert m["fraction_over"] <= 0.01, m
        assert (out / f"diff_cycles_{mode.lower()}.png").is_file()
        ours = mods.images.read_rgba(str(out / f"ours_{mode.lower()}.exr"))
        ref = mods.images.read_rgba(str(out / f"cycles_{mode.lower()}.exr"))
        assert ours.shape == ref.shape == (30, 40, 4)
        # compare.json's "all_pixels" means: over every pixel either image covers, the largest channel error.
        objects = (ours[..., 3] > 0) | (ref[..., 3] > 0)
        err = np.abs(ours[..., :3] - ref[..., :3])[objects]
        a = m["all_pixels"]
        assert a["pixels"] == int(objects.sum()) and m["pixels"] <= a["pixels"]
        assert a["fraction_over"] == pytest.approx(np.mean(err.max(axis=1) > THRESH), abs=1e-9)
        assert a["rmse"] == pytest.approx(np.sqrt(np.mean(err ** 2)), rel=1e-4)
        assert a["max_error"] == pytest.approx(err.max(), rel=1e-4)
    assert all(r["seconds"] > 0 for r in data["renders"]) and len(data["renders"]) == 4
    # The sheet: its layout holds, and it says what compare.json says.
    layout = data["sheet_layout"]
    _check_sheet(mods, _sheet_pixels(mods, out / "sheet.png"), layout)
    texts = [t["text"] for t in layout["texts"]]
    phong = data["modes"]["PHONG"]["cycles"]
    assert f"RMSE {phong['rmse']:.3g}   max {phong['max_error']:.3g}" in texts
    assert f"pixels compared: {phong['pixels']} interior of {phong['all_pixels']['pixels']} all" in texts
    assert {"Shading Lab", "Cycles", "difference (Cycles)", "Flat", "Phong"} <= set(texts)
    assert any(bpy.app.version_string in t for t in texts) and any("40x30 px" in t for t in texts)
    assert len(layout["tiles"]) == 6
    for args, message in ((("--engines", "prman"), "unknown engine"), (("--size", "0x30"), "--size"),
                          (("--size", "big"), "--size")):
        proc = run_blender("--command", "shading_lab", "compare", scene_file, *args, "--output", out)
        assert proc.returncode == 1 and message in error_lines(proc.stderr)[0], proc.stderr


def test_compare_size_is_put_back_and_default_size_keeps_the_aspect(mods, empty_scene, tmp_path):
    scenes.sphere_scene()
    r = empty_scene.render
    r.resolution_x, r.resolution_y, r.resolution_percentage = 1920, 1080, 50
    assert mods.compare.scene_size(empty_scene) == (960, 540)
    assert mods.compare.default_size((1920, 1080)) == (640, 360)
    assert mods.compare.default_size((1080, 1920)) == (360, 640)
    assert mods.compare.default_size((300, 200)) == (300, 200)              # never enlarged
    params = empty_scene.shading_lab.to_params()
    report = mods.compare.run_compare(bpy.context, params, ["cycles"], ["PHONG"], str(tmp_path),
                                      samples={"cycles": 16}, size=(32, 18))
    assert report["size"] == [32, 18] and report["scene_size"] == [960, 540]
    assert mods.images.read_rgba(str(tmp_path / "ours_phong.exr")).shape == (18, 32, 4)
    assert (r.resolution_x, r.resolution_y, r.resolution_percentage) == (1920, 1080, 50)

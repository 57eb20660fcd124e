"""Ray-traced shadows in Blender, on every target: a cube over a subdivided
plane under a point light. Under the cube's exact shadow (the projection of
its top face from the light) the plane gets the ambient term alone; outside
it the image is the one with shadows Off; Off is what it was."""

import numpy as np
import pytest

import bpy
from conftest import image_pixels, read_attribute, read_json, run_blender
import scenes

LIGHT_Z = 3.0
#: The cube (size 0.8, centre z = 1) casts the square |x|, |y| < 0.4 * 3 / (3 - 1.4) = 0.75.
SHADOW_HALF = 0.4 * LIGHT_Z / (LIGHT_Z - 1.4)


def cube_over_plane():
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=48, y_subdivisions=48, size=4.0)
    plane = bpy.context.active_object
    plane.name = "Plane"
    scenes.add_cube(size=0.8, location=(0, 0, 1.0))
    scenes.add_light("POINT", location=(0, 0, LIGHT_Z), intensity=1.0)
    scenes.add_camera(location=(0, 0, 8), look_at=(0, 0, 0), ortho=True)
    bpy.context.scene.camera.data.ortho_scale = 4.0
    bpy.context.view_layer.objects.active = plane
    s = bpy.context.scene.shading_lab
    s.ka, s.kd, s.ks, s.base_color, s.ambient_color = 0.2, 0.7, 0.0, (0.8, 0.6, 0.4), (1, 1, 1)
    return plane


AMBIENT = 0.2 * np.array([0.8, 0.6, 0.4])


def shade(scene, target, mode, shadows):
    s = scene.shading_lab
    s.target, s.mode, s.shadows, s.overwrite = target, mode, shadows, True
    s.resolution = 128
    scene.render.resolution_x = scene.render.resolution_y = 96
    scene.render.resolution_percentage = 100
    assert bpy.ops.shading_lab.shade() == {"FINISHED"}
    if target == "VERTEX_COLORS":
        return read_attribute(bpy.data.objects["Plane"].data).copy()
    return image_pixels("ShadingLab Plane" if target == "TEXTURE" else "ShadingLab Render").copy()


def corner_xy(me):
    co = np.empty(len(me.vertices) * 3, np.float32)
    me.vertices.foreach_get("co", co)
    cv = np.empty(len(me.loops), np.int32)
    me.loops.foreach_get("vertex_index", cv)
    return co.reshape(-1, 3)[cv, :2]


@pytest.mark.parametrize("mode", ["FLAT", "GOURAUD"])
def test_vertex_colours_shadowed_inside_lit_outside(empty_scene, mode):
    plane = cube_over_plane()
    off = shade(empty_scene, "VERTEX_COLORS", mode, "OFF")
    on = shade(empty_scene, "VERTEX_COLORS", mode, "RAY_TRACED")
    xy = corner_xy(plane.data)
    if mode == "FLAT":
        # The face centre decides: faces of the grid are 4/48 wide.
        fc = np.empty(len(plane.data.polygons) * 3, np.float32)
        plane.data.polygons.foreach_get("center", fc)
        lp = np.empty(len(plane.data.loops), np.int32)
        for p in plane.data.polygons:
            lp[p.loop_start:p.loop_start + p.loop_total] = p.index
        xy = fc.reshape(-1, 3)[lp, :2]
    m = np.max(np.abs(xy), axis=1)
    inside, outside = m < SHADOW_HALF - 0.02, m > SHADOW_HALF + 0.02
    assert inside.sum() > 100 and outside.sum() > 1000
    np.testing.assert_allclose(on[inside, :3], np.broadcast_to(AMBIENT, (inside.sum(), 3)), rtol=1e-5)
    np.testing.assert_allclose(on[outside], off[outside], rtol=1e-6)
    assert (off[inside, :3] > AMBIENT + 0.1).all()
    assert empty_scene.shading_lab.last_rays.startswith("Shadow rays: ")


def test_texture_phong_shadow_is_the_cube_projection(empty_scene):
    cube_over_plane()
    off = shade(empty_scene, "TEXTURE", "PHONG", "OFF")
    on = shade(empty_scene, "TEXTURE", "PHONG", "RAY_TRACED")
    n = off.shape[0]
    g = (np.arange(n) + 0.5) / n * 4.0 - 2.0                   # the grid's UV spans it
    X, Y = np.meshgrid(g, g, indexing="xy")
    m = np.maximum(np.abs(X), np.abs(Y))
    h = 4.0 / n
    inside, outside = m < SHADOW_HALF - 2 * h, m > SHADOW_HALF + 2 * h
    np.testing.assert_allclose(on[inside][:, :3], np.broadcast_to(AMBIENT, (inside.sum(), 3)), rtol=1e-5)
    np.testing.assert_allclose(on[outside], off[outside], rtol=1e-6)


def test_render_phong_and_the_shadow_visibility_switch(empty_scene):
    cube_over_plane()
    off = shade(empty_scene, "RENDER", "PHONG", "OFF")
    on = shade(empty_scene, "RENDER", "PHONG", "RAY_TRACED")
    darker = (on[..., :3] < off[..., :3] - 1e-4).any(axis=2)
    assert not (on[..., :3] > off[..., :3] + 1e-5).any()
    # Seen from above, the cube hides |x|, |y| < 0.4 of the plane's shadow (and its top is lit).
    visible_shadow = (2 * SHADOW_HALF) ** 2 - 0.8 ** 2
    frac = darker.mean() * 16.0
    assert abs(frac - visible_shadow) < 0.1 * visible_shadow
    # A cube whose Shadow visibility is off casts none.
    bpy.data.objects["Cube"].visible_shadow = False
    none = shade(empty_scene, "RENDER", "PHONG", "RAY_TRACED")
    np.testing.assert_allclose(none, off, rtol=1e-6)


def test_cli_shadows_and_report(empty_scene, tmp_path):
    cube_over_plane()
    path = str(tmp_path / "scene.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    report = tmp_path / "REPORT.json"
    proc = run_blender("--command", "shading_lab", "shade", path, "--object", "Plane", "--mode", "gouraud",
                       "--shadows", "ray-traced", "--area-samples", "4", "--report", report)
    assert proc.returncode == 0, proc.stderr
    data = read_json(report)
    assert data["settings"]["shadows"] == "RAY_TRACED" and data["settings"]["area_samples"] == 4
    # Gouraud from each corner of the 48 x 48 quads (a flat grid keeps its normals per
    # corner): each faces the light and traces one ray.
    assert data["rays"]["traced"] == 4 * 48 * 48 and data["rays"]["skipped"] == 0
    bad = run_blender("--command", "shading_lab", "shade", path, "--shadows", "soft", "--report", report)
    assert bad.returncode != 0 and "shading_lab: error:" in bad.stderr
    bad = run_blender("--command", "shading_lab", "shade", path, "--area-samples", "0", "--report", report)
    assert bad.returncode != 0 and "area shadow samples" in bad.stderr


def test_physical_diffuse_shadows_match_cycles(empty_scene, extension):
    """PHYSICAL units, Kd only, a point light of radius 0 and a sun of angle 0:
    a sphere casting its shadow on a plane, against Cycles' Diffuse BSDF
    (direct light, which traces shadows): Blender's rule, at most 1 % of the
    interior pixels over 0.016."""
    import importlib

    compare = importlib.import_module(f"{extension.__name__}.addon.compare")
    render = importlib.import_module(f"{extension.__name__}.addon.render")
    bpy.ops.mesh.primitive_plane_add(size=6.0)
    scenes.add_uv_sphere(segments=64, rings=32, location=(0.2, 0.1, 1.0))
    scenes.add_light("POINT", location=(1.5, -1.0, 4.0), energy=600.0, color=(1.0, 0.9, 0.8))
    scenes.add_light("SUN", rotation=(0.5, -0.3, 0), energy=2.0, color=(0.7, 0.8, 1.0))
    scenes.add_camera(location=(0, -6, 5), look_at=(0, 0, 0.3))
    empty_scene.render.resolution_x = empty_scene.render.resolution_y = 128
    empty_scene.render.resolution_percentage = 100
    s = empty_scene.shading_lab
    s.units, s.ka, s.ks, s.kd, s.base_color = "PHYSICAL", 0.0, 0.0, 0.8, (0.9, 0.6, 0.4)
    params = s.to_params().with_overrides(target="RENDER", mode="PHONG", shadows="RAY_TRACED",
                                          supersample=4).validate()
    res, camera, objs, lights, *_ = render.render_arrays(bpy.context, params)
    res.edges = compare.edge_mask(objs, camera, params.mode, params.normals)
    ref, _ = compare.engine_render(bpy.context, params, "cycles", "PHYSICAL", samples=64)
    mask = compare.compared_mask(res, ref, "PHONG", res.edges)
    m = compare.compare_arrays(res.rgba, ref, mask)
    print("shadows vs cycles diffuse", m)
    assert m["pixels"] > 5000
    assert m["fraction_over"] <= 0.01, m
    # Without our shadows the same comparison fails where the sphere's shadow lies.
    off, *_ = render.render_arrays(bpy.context, params.with_overrides(shadows="OFF"))
    m_off = compare.compare_arrays(off.rgba, ref, mask)
    assert m_off["fraction_over"] > 0.03, m_off


def test_physical_diffuse_shadowed_texture_matches_cycles_bake(empty_scene):
    """The texture target with shadows against Cycles' DIFFUSE bake (direct
    light and colour) of the same plane under a sphere: Blender's rule on
    the interior texels (at most 1 % over 0.016)."""
    bpy.ops.mesh.primitive_plane_add(size=4.0)
    plane = bpy.context.active_object
    plane.name = "Plane"
    scenes.add_uv_sphere(segments=64, rings=32, location=(0.2, 0.1, 1.0))
    point = scenes.add_light("POINT", location=(1.5, -1.0, 4.0), energy=600.0)
    sun = scenes.add_light("SUN", rotation=(0.5, -0.3, 0), energy=2.0, color=(0.7, 0.8, 1.0))
    point.data.shadow_soft_size = 0.0
    sun.data.angle = 0.0
    empty_scene.world = None
    s = empty_scene.shading_lab
    s.units, s.ka, s.ks, s.kd, s.base_color = "PHYSICAL", 0.0, 0.0, 0.8, (0.9, 0.6, 0.4)
    n = 128
    s.target, s.mode, s.shadows, s.resolution, s.margin, s.overwrite = "TEXTURE", "PHONG", "RAY_TRACED", n, 0, True
    bpy.context.view_layer.objects.active = plane
    s.shadows = "OFF"
    assert bpy.ops.shading_lab.shade() == {"FINISHED"}
    unshadowed = image_pixels("ShadingLab Plane").copy()
    s.shadows = "RAY_TRACED"
    assert bpy.ops.shading_lab.shade() == {"FINISHED"}
    ours = image_pixels("ShadingLab Plane").copy()

    mat = scenes.empty_node_material("Diffuse")
    nodes = mat.node_tree.nodes
    bsdf = nodes.new("ShaderNodeBsdfDiffuse")
    bsdf.inputs["Color"].default_value = (0.8 * 0.9, 0.8 * 0.6, 0.8 * 0.4, 1.0)
    out = nodes.new("ShaderNodeOutputMaterial")
    mat.node_tree.links.new(bsdf.outputs[0], out.inputs["Surface"])
    for ob in (plane, bpy.data.objects["Sphere"]):
        ob.data.materials.append(mat)
    img = bpy.data.images.new("CyclesBake", n, n, alpha=True, float_buffer=True)
    tex = nodes.new("ShaderNodeTexImage")
    tex.image = img
    nodes.active = tex
    scene = empty_scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 1                        # delta lights: one sample at the texel is exact
    scene.cycles.use_denoising = False
    scene.cycles.max_bounces = 0
    bpy.ops.object.select_all(action="DESELECT")
    plane.select_set(True)
    # One bake per light, summed (Cycles picks one light per sample).
    ref = 0
    for keep in (point, sun):
        for light in (point, sun):
            light.hide_render = light is not keep
        assert bpy.ops.object.bake(type="DIFFUSE", pass_filter={"DIRECT", "COLOR"}, target="IMAGE_TEXTURES",
                                   margin=0, use_clear=True) == {"FINISHED"}
        ref = ref + image_pixels("CyclesBake")
    interior = np.zeros((n, n), bool)
    interior[1:-1, 1:-1] = True
    err = np.abs(ours[..., :3] - ref[..., :3]).max(axis=2)[interior]
    dark = (ref[..., :3].max(axis=2) < 0.5 * np.median(ref[..., :3].max(axis=2)))[interior]
    print("shadowed texture vs cycles bake: fraction over", np.mean(err > 0.016), "max", err.max(),
          "shadowed texels", dark.sum())
    assert dark.sum() > 200                         # the shadow is there, in Cycles too
    assert np.mean(err > 0.016) <= 0.01
    err_off = np.abs(unshadowed[..., :3] - ref[..., :3]).max(axis=2)[interior]
    assert np.mean(err_off > 0.016) > 0.05


def test_compare_uses_the_exact_reference_or_says_what_it_lacks(empty_scene, tmp_path):
    cube_over_plane()
    path = tmp_path / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    out = tmp_path / "lecture"
    proc = run_blender("--command", "shading_lab", "compare", path, "--engines", "cycles", "--modes", "phong",
                       "--size", "40x40", "--shadows", "ray-traced", "--output", out)
    assert proc.returncode == 0, proc.stderr
    data = read_json(out / "compare.json")
    m = data["modes"]["PHONG"]["cycles"]
    assert m["reference"] == "node tree" and m["reference_lacks"].startswith("shadows")
    texts = [t["text"] for t in data["sheet_layout"]["texts"]]
    assert f"reference lacks {m['reference_lacks']}" in texts and any("shadows ray-traced" in t for t in texts)
    out = tmp_path / "physical"
    proc = run_blender("--command", "shading_lab", "compare", path, "--engines", "cycles", "--modes", "phong",
                       "--size", "40x40", "--shadows", "ray-traced", "--units", "physical", "--ka", "0",
                       "--output", out)
    assert proc.returncode == 0, proc.stderr
    m = read_json(out / "compare.json")["modes"]["PHONG"]["cycles"]
    assert m["reference"] == "diffuse BSDF" and m["reference_lacks"] == ""
    assert m["fraction_over"] <= 0.01, m


@pytest.mark.parametrize("target,mode", [("VERTEX_COLORS", "GOURAUD"), ("TEXTURE", "PHONG"), ("RENDER", "PHONG")])
def test_live_relight_with_shadows_equals_a_shade_from_scratch(empty_scene, extension, target, mode):
    """Live update with ray-traced shadows: a coefficient change relights with
    no ray, a moved light re-traces that light only, a moved occluder
    rebuilds the BVH; each result equals a shade from scratch."""
    import importlib

    live = importlib.import_module(f"{extension.__name__}.addon.live")
    relight = importlib.import_module(f"{extension.__name__}.addon.relight")
    live.cancel()
    live.free()
    cube_over_plane()
    scenes.add_light("POINT", name="Second", location=(1.0, 0.5, 2.5), intensity=0.5)
    s = empty_scene.shading_lab
    s.target, s.mode, s.shadows, s.overwrite, s.resolution, s.margin = target, mode, "RAY_TRACED", True, 64, 2
    empty_scene.render.resolution_x = empty_scene.render.resolution_y = 48
    empty_scene.render.resolution_percentage = 100
    s.live_update = True

    def live_shade():
        live.cancel()
        assert live.reshade_now(empty_scene) is not None, s.last_error
        return live.state.last_kind

    def now():
        if target == "VERTEX_COLORS":
            return read_attribute(bpy.data.objects["Plane"].data).copy()
        return image_pixels("ShadingLab Plane" if target == "TEXTURE" else "ShadingLab Render").copy()

    def fresh():
        """The same settings shaded by the Shade operator with nothing kept."""
        s.live_update = False
        live.cancel()
        assert bpy.ops.shading_lab.shade() == {"FINISHED"}
        live.cancel()
        return now()

    try:
        assert live_shade() == "rebuild"
        assert live_shade() == "relight"               # the kept samples in their own order: traced once more
        s.kd = 0.4
        bpy.context.view_layer.update()
        assert live_shade() == "relight"
        counts = relight.state.shadows[2].counts()
        assert counts["traced"] == 0 and counts["reused"] > 0, counts
        relit = now()
        np.testing.assert_allclose(relit, fresh(), rtol=2e-6, atol=2e-6)
        s.live_update = True
        assert live_shade() == "rebuild"
        assert live_shade() == "relight"
        bpy.data.objects["Second"].location = (-1.0, 0.5, 2.5)
        bpy.context.view_layer.update()
        kind = live_shade()
        assert kind == "relight"
        counts = relight.state.shadows[2].counts()
        assert counts["traced"] > 0 and counts["reused"] > 0, counts     # one light again, the other kept
        np.testing.assert_allclose(now(), fresh(), rtol=2e-6, atol=2e-6)
        s.live_update = True
        assert live_shade() in ("rebuild", "relight")
        bpy.data.objects["Cube"].location = (0.3, 0.2, 1.0)
        bpy.context.view_layer.update()
        live_shade()
        moved = now()
        np.testing.assert_allclose(moved, fresh(), rtol=2e-6, atol=2e-6)
    finally:
        live.cancel()
        live.free()
        s.live_update = False

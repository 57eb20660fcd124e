"""Mirror reflections through Blender: Cycles' Glossy BSDF at roughness 0 as
the reference (checked to be a perfect mirror with no Fresnel), the render
against Cycles at depth 1 and 2, the command line's options and errors, and
the World colour a missed mirror ray sees."""

import json
import math

import numpy as np
import pytest

import bpy
from conftest import error_lines, run_blender
import scenes
from test_materials import new_material, own
from test_render_compare import SPP, SS, THRESH, _check, _ours, _size, mods  # noqa: F401  (fixture)


def _world(colour, strength=1.0):
    world = bpy.data.worlds.new("World")
    if bpy.app.version < (5, 0, 0):
        world.use_nodes = True
    bg = world.node_tree.nodes.get("Background")
    bg.inputs["Color"].default_value = (*colour, 1.0)
    bg.inputs["Strength"].default_value = strength
    bpy.context.scene.world = world
    return world


def _floor(size=20.0, z=-1.0):
    bpy.ops.mesh.primitive_plane_add(size=size, location=(0, 0, z))
    floor = bpy.context.active_object
    floor.name = "Floor"
    return floor


@pytest.mark.parametrize("elevation", [8.0, 25.0, 55.0, 85.0])
def test_cycles_glossy_at_roughness_0_is_a_perfect_mirror_without_fresnel(mods, empty_scene, elevation):
    """A plane of Glossy BSDF (GGX, roughness 0, colour 0.6) reflecting a
    uniform World: every pixel on the plane is 0.6 times the World's colour,
    at grazing and at steep angles alike. A Fresnel term would make it
    depend on the angle (a dielectric's reflectance is 0.04 head-on and
    nears 1 at grazing angles)."""
    world = (1.0, 0.5, 0.25)
    _world(world)
    floor = _floor(size=200.0, z=0.0)
    mat = scenes.empty_node_material("Mirror")
    nodes = mat.node_tree.nodes
    glossy = nodes.new("ShaderNodeBsdfGlossy")
    glossy.distribution = "GGX"
    glossy.inputs["Color"].default_value = (0.6, 0.6, 0.6, 1.0)
    glossy.inputs["Roughness"].default_value = 0.0
    out = nodes.new("ShaderNodeOutputMaterial")
    mat.node_tree.links.new(glossy.outputs[0], out.inputs["Surface"])
    floor.data.materials.append(mat)
    e = math.radians(elevation)
    scenes.add_camera(location=(0.0, -3.0 * math.cos(e), 3.0 * math.sin(e)), look_at=(0, 0, 0))
    _size(empty_scene, 24, 24)
    c = empty_scene.cycles
    empty_scene.render.engine = "CYCLES"
    c.device, c.samples, c.use_denoising, c.use_adaptive_sampling = "CPU", 4, False, False
    c.max_bounces = c.glossy_bounces = 1
    empty_scene.render.film_transparent = True
    empty_scene.view_settings.view_transform = "Standard"
    rgba = mods.compare._render_to_array(empty_scene)
    plane = rgba[..., 3] == 1
    assert plane.sum() > 200
    np.testing.assert_allclose(rgba[..., :3][plane], np.broadcast_to(0.6 * np.array(world), (plane.sum(), 3)),
                               rtol=2e-3, atol=1e-4)


def _mirror_scene(kr_floor=0.7, kr_ball=0.4):
    sphere = scenes.add_uv_sphere(segments=48, rings=24)
    sphere.location = (0.0, 0.0, 0.3)
    scenes.add_light("POINT", location=(2.0, -2.5, 3.0), intensity=0.8, color=(1.0, 0.9, 0.8))
    scenes.add_camera(location=(0.0, -6.0, 1.6), look_at=(0.0, 0.0, -0.4))
    floor = _floor(size=12.0, z=-0.9)
    ball = new_material("Ball", (0.9, 0.4, 0.2))
    own(ball, ka=0.1, kd=0.6, ks=0.4, shininess=24.0, kr=kr_ball, base_color_from="SETTING",
        base_color=(0.9, 0.4, 0.2))
    sphere.data.materials.append(ball)
    mirror = new_material("Mirror", (0.2, 0.3, 0.4))
    own(mirror, ka=0.1, kd=0.3, ks=0.0, kr=kr_floor, base_color_from="SETTING", base_color=(0.2, 0.3, 0.4))
    floor.data.materials.append(mirror)
    _world((0.25, 0.3, 0.35))
    bpy.context.view_layer.objects.active = sphere
    bpy.context.view_layer.update()
    return sphere, floor


@pytest.mark.parametrize("depth", [1, 2])
def test_reflections_match_cycles_glossy_reference(mods, empty_scene, depth):
    _mirror_scene()
    _size(empty_scene, 96, 72)
    empty_scene.shading_lab.reflection_depth = depth
    res, params = _ours(mods, bpy.context, mode="PHONG")
    assert params.reflection_depth == depth and len(res.reflection_rays) == depth
    ref, _ = mods.compare.engine_render(bpy.context, params, "cycles", "FORMULA", samples=SPP)
    m = _check(mods, res, ref, "PHONG")
    print(f"depth {depth} vs cycles: {m}")
    # The reflection is there: without it the floor is far from the reference.
    flat, _ = _ours(mods, bpy.context, mode="PHONG", reflection_depth=0)
    mask = mods.compare.compared_mask(flat, ref, "PHONG", res.edges)
    off = mods.compare.compare_arrays(flat.rgba, ref, mask)
    assert off["fraction_over"] > 0.2, off
    assert not [mt for mt in bpy.data.materials if mt.name.startswith("ShadingLab Reference")]


def test_world_colour_is_the_background_and_black_without_a_world(mods, empty_scene):
    assert empty_scene.world is None or True
    empty_scene.world = None
    assert mods.render.world_color(empty_scene) == (0.0, 0.0, 0.0)
    _world((0.2, 0.4, 0.6), strength=2.0)
    assert mods.render.world_color(empty_scene) == pytest.approx((0.4, 0.8, 1.2))


def test_cli_reflections_options_report_and_errors(mods, empty_scene, tmp_path):
    _mirror_scene()
    _size(empty_scene, 32, 24)
    path = tmp_path / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    report, out = tmp_path / "REPORT.json", tmp_path / "r.exr"
    proc = run_blender("--command", "shading_lab", "shade", path, "--target", "render", "--mode", "phong",
                       "--reflection-depth", "2", "--supersample", "1", "--output", out, "--report", report)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(report.read_text())
    assert data["settings"]["reflection_depth"] == 2
    bounces = data["rays"]["reflection"]
    assert len(bounces) == 2 and bounces[0] > 100 and 0 < bounces[1] < bounces[0]
    for args, pattern in ((["--kr", "1.5"], "Kr must lie in [0, 1]"),
                          (["--reflection-depth", "9"], "reflection depth must be a whole number from 0 to 8"),
                          (["--reflection-depth", "-1"], "reflection depth must be a whole number from 0 to 8")):
        proc = run_blender("--command", "shading_lab", "shade", path, "--target", "render", *args,
                           "--output", tmp_path / "bad.exr")
        lines = error_lines(proc.stderr)
        assert proc.returncode == 1 and len(lines) == 1 and pattern in lines[0], proc.stderr
        assert not (tmp_path / "bad.exr").exists()
    # Reflections need the camera: V at the mirror is the camera's (spec 3, 11).
    bpy.data.objects.remove(bpy.data.objects["Camera"])
    nocam = tmp_path / "nocam.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(nocam), copy=True)
    proc = run_blender("--command", "shading_lab", "shade", nocam, "--target", "render", "--kr", "0.5",
                       "--ks", "0", "--output", tmp_path / "bad.exr")
    lines = error_lines(proc.stderr)
    assert proc.returncode == 1 and len(lines) == 1 and "camera" in lines[0], proc.stderr


def test_cli_texture_bake_traces_reflections_and_counts_their_rays(mods, empty_scene, tmp_path):
    """The floor (Kr 0.7) baked through the command line: no warning that
    reflections are left out, one mirror ray per texel at the first bounce
    and fewer (those that met the sphere, Kr 0.4) at the second; --kr 0 on
    an object without materials of its own gives none."""
    _mirror_scene()
    path = tmp_path / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    report, out = tmp_path / "REPORT.json", tmp_path / "t.exr"
    proc = run_blender("--command", "shading_lab", "shade", path, "--object", "Floor", "--target", "texture",
                       "--mode", "phong", "--resolution", "16", "--kr", "0.5", "--reflection-depth", "2",
                       "--output", out, "--report", report)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(report.read_text())
    assert not [w for w in data["warnings"] if "reflection" in w], data["warnings"]
    bounces = data["rays"]["reflection"]
    assert len(bounces) == 2 and bounces[0] == 16 * 16 and 0 < bounces[1] < bounces[0], bounces


def test_vertex_colours_trace_reflections_per_corner(mods, empty_scene):
    """The floor's four corners each send a mirror ray (Gouraud); with depth 0
    there are none, and the colours are the local model's."""
    sphere, floor = _mirror_scene()
    s = empty_scene.shading_lab
    s.target, s.mode = "VERTEX_COLORS", "GOURAUD"
    result = mods.shade.shade_object(bpy.context, floor, s.to_params())
    assert not [w for w in result.warnings if "reflection" in w], result.warnings
    assert result.rays["reflection"][0] == len(floor.data.loops)
    lit = np.array([c for d in floor.data.attributes[s.attribute_name].data for c in d.color[:3]])
    s.reflection_depth, s.overwrite = 0, True
    result = mods.shade.shade_object(bpy.context, floor, s.to_params())
    assert not (result.rays or {}).get("reflection")
    local = np.array([c for d in floor.data.attributes[s.attribute_name].data for c in d.color[:3]])
    assert np.all(lit >= local - 1e-6) and np.any(lit > local + 0.01)    # + Kr times the World, at least


def test_cycles_counts_the_last_mirror_ray_as_direct_light(mods, empty_scene):
    """Why the comparison gives Cycles Reflection Depth - 1 glossy bounces:
    between a mirror floor (Glossy 0.5) and a mirror ceiling (Glossy 0.5 plus
    an emission of 0.1), seen straight down, the floor shows 0.5 x 0.1 with 0
    and 1 bounces, and 0.05 + 0.5^3 x 0.1 with 2 and 3: the emission met by
    the last mirror ray is direct light, so d mirror rays take d - 1 bounces."""
    _world((1.0, 1.0, 1.0))

    def glossy(name, c, emit=0.0):
        m = scenes.empty_node_material(name)
        nodes, links = m.node_tree.nodes, m.node_tree.links
        g = nodes.new("ShaderNodeBsdfGlossy")
        g.distribution = "GGX"
        g.inputs["Roughness"].default_value = 0.0
        g.inputs["Color"].default_value = (c, c, c, 1.0)
        e = nodes.new("ShaderNodeEmission")
        e.inputs["Color"].default_value = (emit, emit, emit, 1.0)
        add, out = nodes.new("ShaderNodeAddShader"), nodes.new("ShaderNodeOutputMaterial")
        links.new(g.outputs[0], add.inputs[0])
        links.new(e.outputs[0], add.inputs[1])
        links.new(add.outputs[0], out.inputs["Surface"])
        return m

    _floor(size=200.0, z=0.0).data.materials.append(glossy("Floor", 0.5))
    ceiling = _floor(size=200.0, z=2.0)
    ceiling.rotation_euler = (math.pi, 0.0, 0.0)
    ceiling.data.materials.append(glossy("Ceiling", 0.5, 0.1))
    cam = scenes.add_camera(location=(0.0, 0.0, 1.0), look_at=(0.0, 0.0, 0.0))
    cam.rotation_euler = (0.0, 0.0, 0.0)
    _size(empty_scene, 8, 8)
    empty_scene.render.engine = "CYCLES"
    c = empty_scene.cycles
    c.device, c.samples, c.use_denoising, c.use_adaptive_sampling = "CPU", 4, False, False
    for name in ("diffuse_bounces", "transmission_bounces", "volume_bounces", "transparent_max_bounces"):
        setattr(c, name, 0)
    empty_scene.view_settings.view_transform = "Standard"
    seen = []
    for bounces in (0, 1, 2, 3):
        c.max_bounces = c.glossy_bounces = bounces
        seen.append(float(mods.compare._render_to_array(empty_scene)[4, 4, 0]))
    np.testing.assert_allclose(seen, [0.05, 0.05, 0.0625, 0.0625], rtol=1e-3)

"""Materials (spec 10) in Blender: coefficients per material slot, Cd from
the material, its image (sRGB PNG, Non-Color EXR) or a colour attribute, and
every bad input a warning with a finite result. References are computed
here: the model by blender_tests/reference.py, images decoded from their
files with OpenImageIO and the sRGB formula, bilinear filtering by hand."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

import bpy
from mathutils import Vector
from conftest import image_pixels, read_attribute
import reference
import scenes


def srgb_decode(c):
    c = np.asarray(c, np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def bilinear(pixels, u, v):
    """Bilinear (REPEAT) of ``pixels (h, w, 3)`` (row 0 at the bottom), texel centres at (i + 0.5)/w."""
    h, w = pixels.shape[:2]
    x, y = u * w - 0.5, v * h - 0.5
    i0, j0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = (x - i0)[:, None], (y - j0)[:, None]
    out = 0.0
    for dj, wy in ((0, 1 - fy), (1, fy)):
        for di, wx in ((0, 1 - fx), (1, fx)):
            out = out + wx * wy * pixels[(j0 + dj) % h, (i0 + di) % w]
    return out


def own(mat, **values):
    s = mat.shading_lab
    s.use_scene_settings = False
    for k, v in values.items():
        setattr(s, k, v)
    return s


def new_material(name, colour=(0.8, 0.8, 0.8)):
    mat = bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    bsdf = mat.node_tree.nodes.get("Principled BSDF")
    bsdf.inputs["Base Color"].default_value = (*colour, 1.0)
    return mat


def textured_material(name, img, uv_map=None):
    mat = new_material(name)
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    tex = nodes.new("ShaderNodeTexImage")
    tex.image = img
    links.new(tex.outputs["Color"], nodes["Principled BSDF"].inputs["Base Color"])
    if uv_map is not None:
        uv = nodes.new("ShaderNodeUVMap")
        uv.uv_map = uv_map
        links.new(uv.outputs["UV"], tex.inputs["Vector"])
    return mat


# ------------------------------------------------------------------ coefficients per material

@pytest.fixture
def two_material_cube(empty_scene):
    cube = scenes.add_cube()
    scenes.add_light("POINT", location=(3.0, -2.0, 4.0), intensity=0.9)
    scenes.add_camera(location=(4.0, -5.0, 3.0))
    red, blue = new_material("Red"), new_material("Blue")
    own(red, ka=0.2, kd=0.6, ks=0.4, shininess=12.0, base_color=(0.9, 0.1, 0.05))
    own(blue, ka=0.05, kd=0.9, ks=0.0, base_color=(0.1, 0.2, 0.8), base_color_from="SETTING")
    cube.data.materials.append(red)
    cube.data.materials.append(blue)
    for k, poly in enumerate(cube.data.polygons):
        poly.material_index = k % 2
    empty_scene.shading_lab.ka, empty_scene.shading_lab.kd, empty_scene.shading_lab.ks = 0.3, 0.3, 0.3
    return cube, red, blue


def _settings(mat, scene):
    """The reference's settings for a material with its own values."""
    s, g = mat.shading_lab, scene.shading_lab
    return SimpleNamespace(ka=s.ka, kd=s.kd, ks=s.ks, shininess=s.shininess, base_color=tuple(s.base_color),
                           specular_color=tuple(s.specular_color), ambient_color=tuple(g.ambient_color),
                           specular_model=g.specular_model)


def test_two_materials_on_one_cube_each_face_its_formula(two_material_cube, empty_scene):
    cube, red, blue = two_material_cube
    assert bpy.ops.shading_lab.shade(mode="FLAT", target="VERTEX_COLORS") == {"FINISHED"}
    got = read_attribute(cube.data)[:, :3]
    dg = bpy.context.evaluated_depsgraph_get()
    lights, viewer = reference.lights_of(empty_scene, dg), reference.viewer_of(empty_scene, dg)
    mw = cube.matrix_world
    for poly in cube.data.polygons:
        s = _settings((red, blue)[poly.material_index], empty_scene)
        want = reference.evaluate(mw @ poly.center, (mw.to_3x3() @ poly.normal).normalized(), lights, viewer, s)
        for li in poly.loop_indices:
            np.testing.assert_allclose(got[li], want, atol=1e-5)
    # The two materials differ, and a material on scene settings would shade as the scene.
    assert not np.allclose(got[0], got[4])
    blue.shading_lab.use_scene_settings = True
    bpy.ops.shading_lab.shade(mode="FLAT", target="VERTEX_COLORS")
    again = read_attribute(cube.data)[:, :3]
    poly = cube.data.polygons[1]
    want = reference.evaluate(mw @ poly.center, (mw.to_3x3() @ poly.normal).normalized(), lights, viewer,
                              empty_scene.shading_lab)
    np.testing.assert_allclose(again[poly.loop_start], want, atol=1e-5)


def test_object_slot_link_is_honoured(two_material_cube, empty_scene):
    cube, red, blue = two_material_cube
    green = new_material("Green")
    own(green, ka=1.0, kd=0.0, ks=0.0, base_color=(0.0, 1.0, 0.0))
    cube.material_slots[0].link = "OBJECT"
    cube.material_slots[0].material = green
    bpy.ops.shading_lab.shade(mode="FLAT", target="VERTEX_COLORS")
    got = read_attribute(cube.data)[:, :3]
    np.testing.assert_allclose(got[cube.data.polygons[0].loop_start], (0.0, 1.0, 0.0), atol=1e-6)


def test_base_color_from_material_takes_the_principled_value(two_material_cube, empty_scene):
    cube, red, _blue = two_material_cube
    red.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (0.2, 0.4, 0.6, 1.0)
    own(red, ka=1.0, kd=0.0, ks=0.0, base_color_from="MATERIAL")
    bpy.ops.shading_lab.shade(mode="FLAT", target="VERTEX_COLORS")
    got = read_attribute(cube.data)[:, :3]
    np.testing.assert_allclose(got[cube.data.polygons[0].loop_start], (0.2, 0.4, 0.6), atol=1e-6)
    # No Principled BSDF: the viewport display colour.
    red.node_tree.nodes.remove(red.node_tree.nodes["Principled BSDF"])
    red.diffuse_color = (0.7, 0.5, 0.3, 1.0)
    bpy.ops.shading_lab.shade(mode="FLAT", target="VERTEX_COLORS")
    got = read_attribute(cube.data)[:, :3]
    np.testing.assert_allclose(got[cube.data.polygons[0].loop_start], (0.7, 0.5, 0.3), atol=1e-6)


def test_a_bad_coefficient_names_its_material(two_material_cube):
    _cube, red, _blue = two_material_cube
    red.shading_lab.kd = 1.5
    with pytest.raises(RuntimeError, match="Red"):
        bpy.ops.shading_lab.shade(mode="FLAT", target="VERTEX_COLORS")


# ------------------------------------------------------------------ images

W, H = 5, 4


def _write_image(path, values, kind):
    """A ``(H, W, 3)`` image file, written and read back by OpenImageIO: the
    PNG's 8-bit values as 0..1 (top row first in the file) or the EXR's floats."""
    import OpenImageIO as oiio

    top_first = values[::-1]
    spec = oiio.ImageSpec(W, H, 3, oiio.UINT8 if kind == "png" else oiio.FLOAT)
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), spec)
    out.write_image(top_first.astype(np.float32))
    out.close()
    back = oiio.ImageInput.open(str(path))
    data = back.read_image(oiio.FLOAT)
    back.close()
    return np.asarray(data, np.float64).reshape(H, W, 3)[::-1]              # row 0 at the bottom


@pytest.fixture(params=["png", "exr"])
def textured_plane(request, empty_scene, tmp_path):
    rng = np.random.default_rng(21)
    kind = request.param
    stored = _write_image(tmp_path / f"tex.{kind}", rng.random((H, W, 3)), kind)
    img = bpy.data.images.load(str(tmp_path / f"tex.{kind}"))
    img.colorspace_settings.name = "sRGB" if kind == "png" else "Non-Color"
    linear = srgb_decode(stored) if kind == "png" else stored
    bpy.ops.mesh.primitive_plane_add(size=2.0)
    plane = bpy.context.active_object
    mat = textured_material("Tex", img)
    own(mat, ka=1.0, kd=0.0, ks=0.0, base_color_from="IMAGE")
    plane.data.materials.append(mat)
    empty_scene.shading_lab.ambient_color = (1.0, 1.0, 1.0)
    empty_scene.shading_lab.ks = 0.0
    return plane, linear


def test_textured_plane_bake_is_the_image_at_texel_centres(textured_plane):
    plane, linear = textured_plane
    n = 16
    assert bpy.ops.shading_lab.shade(mode="PHONG", target="TEXTURE", resolution=n, margin=0) == {"FINISHED"}
    px = image_pixels(f"ShadingLab {plane.name}")
    ii, jj = np.meshgrid(np.arange(n), np.arange(n))
    want = bilinear(linear, (ii.ravel() + 0.5) / n, (jj.ravel() + 0.5) / n).reshape(n, n, 3)
    assert np.all(px[..., 3] == 1)
    np.testing.assert_allclose(px[..., :3], want, atol=2e-5)


def test_textured_plane_render_is_the_image_at_pixel_centres(textured_plane, empty_scene):
    plane, linear = textured_plane
    scenes.add_camera(location=(0, 0, 5), look_at=(0, 0, 0), ortho=True)
    empty_scene.camera.data.ortho_scale = 2.0
    empty_scene.camera.rotation_euler = (0, 0, 0)
    r = empty_scene.render
    r.resolution_x = r.resolution_y = 12
    r.resolution_percentage = 100
    for mode in ("FLAT", "GOURAUD", "PHONG"):
        assert bpy.ops.shading_lab.shade(mode=mode, target="RENDER") == {"FINISHED"}
        px = image_pixels("ShadingLab Render")
        ii, jj = np.meshgrid(np.arange(12), np.arange(12))
        want = bilinear(linear, (ii.ravel() + 0.5) / 12, (jj.ravel() + 0.5) / 12).reshape(12, 12, 3)
        np.testing.assert_allclose(px[..., :3], want, atol=3e-5, err_msg=mode)


def test_gouraud_with_a_texture_keeps_its_detail(textured_plane):
    plane, linear = textured_plane
    n = 16
    bpy.ops.shading_lab.shade(mode="GOURAUD", target="TEXTURE", resolution=n, margin=0)
    g = image_pixels(f"ShadingLab {plane.name}").copy()
    bpy.ops.shading_lab.shade(mode="PHONG", target="TEXTURE", resolution=n, margin=0)
    p = image_pixels(f"ShadingLab {plane.name}")
    np.testing.assert_allclose(g, p, atol=1e-5)          # the light off: Cd per texel, not per corner
    assert g[..., :3].std() > 0.05


def test_vertex_colours_take_the_image_at_the_corner(textured_plane):
    plane, linear = textured_plane
    bpy.ops.shading_lab.shade(mode="GOURAUD", target="VERTEX_COLORS")
    got = read_attribute(plane.data)[:, :3]
    uv = np.array([d.uv[:] for d in plane.data.uv_layers.active.data])
    np.testing.assert_allclose(got, bilinear(linear, uv[:, 0], uv[:, 1]), atol=2e-5)


# ------------------------------------------------------------------ attributes

def test_attribute_cd_byte_colours_decoded_from_srgb(empty_scene):
    bpy.ops.mesh.primitive_plane_add(size=2.0)
    plane = bpy.context.active_object
    me = plane.data
    attr = me.color_attributes.new("Paint", "BYTE_COLOR", "CORNER")
    srgb = np.random.default_rng(4).integers(0, 256, (len(me.loops), 3)) / 255.0
    for k, d in enumerate(attr.data):
        d.color_srgb = (*srgb[k], 1.0)
    mat = new_material("Painted")
    own(mat, ka=1.0, kd=0.0, ks=0.0, base_color_from="ATTRIBUTE", attribute_name="Paint")
    me.materials.append(mat)
    empty_scene.shading_lab.ks = 0.0
    bpy.ops.shading_lab.shade(mode="GOURAUD", target="VERTEX_COLORS")
    got = read_attribute(me)[:, :3]
    np.testing.assert_allclose(got, srgb_decode(srgb), atol=2e-3)   # byte precision of the stored colour


# ------------------------------------------------------------------ bad input

def _bad_scene(scene):
    bpy.ops.mesh.primitive_plane_add(size=2.0)
    plane = bpy.context.active_object
    scenes.add_light("POINT", location=(0, 0, 3))
    scene.shading_lab.ks = 0.0
    return plane


def _missing_image(mat, tmp_path):
    img = bpy.data.images.new("Gone", 4, 4)
    img.source = "FILE"
    img.filepath = str(tmp_path / "gone.png")
    img.reload()
    return textured_material(mat, img)


def _packed_unreadable(mat, tmp_path):
    path = tmp_path / "junk.png"
    path.write_bytes(b"not an image at all")
    img = bpy.data.images.load(str(path), check_existing=False)
    img.pack()
    return textured_material(mat, img)


def _no_principled(mat, tmp_path):
    m = new_material(mat)
    nodes = m.node_tree.nodes
    nodes.remove(nodes["Principled BSDF"])
    diffuse = nodes.new("ShaderNodeBsdfDiffuse")
    m.node_tree.links.new(diffuse.outputs[0], nodes["Material Output"].inputs["Surface"])
    return m


def _linked_to_noise(mat, tmp_path):
    m = new_material(mat)
    noise = m.node_tree.nodes.new("ShaderNodeTexNoise")
    m.node_tree.links.new(noise.outputs["Color"], m.node_tree.nodes["Principled BSDF"].inputs["Base Color"])
    return m


def _missing_uv_map(mat, tmp_path):
    img = bpy.data.images.new("Fine", 4, 4)
    return textured_material(mat, img, uv_map="NoSuchMap")


BAD = {"missing image": (_missing_image, "IMAGE", "missing"),
       "packed unreadable": (_packed_unreadable, "IMAGE", "packed but could not be read"),
       "no principled": (_no_principled, "IMAGE", "no Principled BSDF"),
       "linked to noise": (_linked_to_noise, "IMAGE", "not an Image Texture"),
       "missing uv map": (_missing_uv_map, "IMAGE", "UV map 'NoSuchMap'"),
       "missing attribute": (lambda name, _tmp: new_material(name), "ATTRIBUTE", "colour attribute 'Nope'")}


@pytest.mark.parametrize("case", sorted(BAD))
@pytest.mark.parametrize("target", ["VERTEX_COLORS", "TEXTURE", "RENDER"])
def test_bad_input_warns_and_falls_back_to_the_material_colour(case, target, empty_scene, tmp_path):
    plane = _bad_scene(empty_scene)
    make, source, words = BAD[case]
    mat = make("Bad", tmp_path)
    bsdf = mat.node_tree.nodes.get("Principled BSDF")
    colour = (0.25, 0.5, 0.75)
    if bsdf is not None:
        bsdf.inputs["Base Color"].default_value = (*colour, 1.0)
    else:
        mat.diffuse_color = (*colour, 1.0)
    own(mat, ka=1.0, kd=0.0, ks=0.0, base_color_from=source, attribute_name="Nope")
    plane.data.materials.append(mat)
    if target == "RENDER":
        scenes.add_camera(location=(0, 0, 5), look_at=(0, 0, 0), ortho=True)
        empty_scene.camera.rotation_euler = (0, 0, 0)
        empty_scene.camera.data.ortho_scale = 1.5
        r = empty_scene.render
        r.resolution_x = r.resolution_y = 8
        r.resolution_percentage = 100
    from bl_ext.user_default.shading_lab.addon import shade as shade_mod

    params = empty_scene.shading_lab.to_params().with_overrides(mode="FLAT", target=target, resolution=8, margin=0)
    result = shade_mod.shade_object(bpy.context, plane, params)
    assert any(words in w for w in result.warnings), result.warnings
    if target == "VERTEX_COLORS":
        got = read_attribute(plane.data)[:, :3]
    else:
        got = image_pixels(result.output)[..., :3].reshape(-1, 3)
    assert np.isfinite(got).all()
    np.testing.assert_allclose(got, np.broadcast_to(colour, got.shape), atol=1e-5)


def test_material_index_beyond_the_slots_warns(two_material_cube, empty_scene):
    cube, _red, _blue = two_material_cube
    cube.data.polygons[0].material_index = 7
    from bl_ext.user_default.shading_lab.addon import shade as shade_mod

    params = empty_scene.shading_lab.to_params().with_overrides(mode="FLAT", target="VERTEX_COLORS")
    result = shade_mod.shade_object(bpy.context, cube, params)
    assert any("beyond" in w for w in result.warnings), result.warnings
    assert np.isfinite(read_attribute(cube.data)).all()


# ------------------------------------------------------------------ live relighting

def test_a_material_change_relights_and_equals_a_shade_from_scratch(empty_scene):
    import importlib
    from conftest import EXTENSION_MODULE

    live = importlib.import_module(EXTENSION_MODULE + ".addon.live")
    tol = importlib.import_module(EXTENSION_MODULE + ".lib_shading.tolerances").REORDERED_SUM_RTOL
    live.cancel()
    live.free()
    sphere = scenes.sphere_scene(segments=12, rings=6)
    img = bpy.data.images.new("Checker", 4, 4)
    img.pixels.foreach_set(np.random.default_rng(2).random(64).astype(np.float32))
    red, tex = new_material("Red"), textured_material("Tex", img)
    own(red, ka=0.2, kd=0.6, ks=0.4, base_color=(0.9, 0.2, 0.1))
    own(tex, ka=0.1, kd=0.8, ks=0.2, base_color_from="IMAGE")
    sphere.data.materials.append(red)
    sphere.data.materials.append(tex)
    for k, poly in enumerate(sphere.data.polygons):
        poly.material_index = k % 2
    s = empty_scene.shading_lab
    s.resolution, s.margin = 32, 2
    r = empty_scene.render
    r.resolution_x, r.resolution_y, r.resolution_percentage = 40, 30, 100
    s.live_update = True
    live.cancel()

    def shade_live():
        live.cancel()
        assert live.reshade_now(empty_scene) is not None, s.last_error
        return live.state.last_kind

    def output(target):
        return image_pixels("ShadingLab Render" if target == "RENDER" else "ShadingLab Sphere").copy()

    try:
        for target in ("TEXTURE", "RENDER"):
            for mode in ("FLAT", "GOURAUD", "PHONG"):
                s.target, s.mode = target, mode
                assert shade_live() == "rebuild"
                before = output(target)
                red.shading_lab.kd = 0.2
                tex.shading_lab.ka = 0.4
                assert shade_live() == "relight", (target, mode)
                relit = output(target)
                live.free()
                s.live_update = False
                assert bpy.ops.shading_lab.shade() == {"FINISHED"}
                s.live_update = True
                live.cancel()
                fresh = output(target)
                assert not np.allclose(relit, before)
                np.testing.assert_allclose(relit, fresh, rtol=tol, atol=tol)
                # The image repainted: a relight that samples the new pixels.
                assert shade_live() == "rebuild"
                old = np.empty(64, np.float32)
                img.pixels.foreach_get(old)
                img.pixels.foreach_set(old[::-1].copy())
                assert shade_live() == "relight"
                relit = output(target)
                live.free()
                s.live_update = False
                assert bpy.ops.shading_lab.shade() == {"FINISHED"}
                s.live_update = True
                live.cancel()
                np.testing.assert_allclose(relit, output(target), rtol=tol, atol=tol)
                img.pixels.foreach_set(old)
                red.shading_lab.kd, tex.shading_lab.ka = 0.6, 0.1
                live.free()
    finally:
        s.live_update = False
        live.cancel()
        live.free()


# ------------------------------------------------------------------ the comparison's node-tree reference

def test_phong_with_an_image_cd_matches_cycles_node_reference(empty_scene, extension):
    import importlib

    for name in ("render", "compare", "reference_material"):
        importlib.import_module(f"{extension.__name__}.addon.{name}")
    addon = extension.addon
    sphere = scenes.sphere_scene(segments=24, rings=12)
    bpy.ops.mesh.primitive_plane_add(size=6.0, location=(0, 0, -1.0))
    floor = bpy.context.active_object
    # A smooth 8-bit sRGB image: Cycles filters such an image before it decodes it (measured: 0.15 apart
    # from the decoded image filtered on a 4 x 4 checker), the shade decodes first, as the spec says.
    img = bpy.data.images.new("Gradient", 16, 16)
    y, x = np.indices((16, 16)) / 15.0
    rgba = np.stack([0.2 + 0.7 * x, 0.3 + 0.4 * y * x, 0.8 - 0.6 * y, np.ones((16, 16))], axis=2)
    img.pixels.foreach_set(rgba.astype(np.float32).ravel())
    tex = textured_material("Floor", img)
    own(tex, ka=0.2, kd=0.7, ks=0.2, shininess=16.0, base_color_from="IMAGE")
    floor.data.materials.append(tex)
    red = new_material("Red")
    own(red, ka=0.1, kd=0.6, ks=0.5, shininess=24.0, base_color=(0.9, 0.2, 0.1))
    sphere.data.materials.append(red)
    r = empty_scene.render
    r.resolution_x, r.resolution_y, r.resolution_percentage = 96, 72, 100
    params = empty_scene.shading_lab.to_params().with_overrides(target="RENDER", mode="PHONG",
                                                                supersample=4).validate()
    res, camera, objs, _lights, *_ = addon.render.render_arrays(bpy.context, params)
    res.edges = addon.compare.edge_mask(objs, camera, params.mode, params.normals)
    ref, _ = addon.compare.engine_render(bpy.context, params, "cycles", "FORMULA", samples=48)
    mask = addon.compare.compared_mask(res, ref, "PHONG", res.edges)
    m = addon.compare.compare_arrays(res.rgba, ref, mask)
    assert m["pixels"] > 1500, m
    assert m["fraction_over"] <= 0.01, m
    # The floor shows its texture in both (it is not one colour).
    assert res.rgba[5:20, :, :3].std(axis=(0, 1)).max() > 0.05
    assert sphere.material_slots[0].material == red and floor.material_slots[0].material == tex
    assert not [mt for mt in bpy.data.materials if mt.name.startswith("ShadingLab Reference")]

"""The sidebar panels, drawn with a recording UILayout against the real RNA
of the installed add-on: what they show, what they grey out and why, and
the Shade operator's poll messages."""

import itertools

import bpy
import pytest

from layout_recorder import draw


def panels():
    """Every registered Shading Lab panel (ours and the other features')."""
    found = [c for c in bpy.types.Panel.__subclasses__()
             if getattr(c, "bl_category", "") == "Shading Lab" and c.is_registered]
    assert "SHADINGLAB_PT_main" in {c.__name__ for c in found}
    return sorted(found, key=lambda c: c.__name__)


def panel(name):
    return getattr(bpy.types, name)


@pytest.fixture
def scene(empty_scene):
    bpy.ops.mesh.primitive_uv_sphere_add(segments=16, ring_count=8)
    sphere = bpy.context.active_object
    bpy.ops.object.light_add(type="POINT", location=(3, -3, 4))
    bpy.ops.object.light_add(type="AREA", location=(-3, -3, 4))
    bpy.ops.object.camera_add(location=(0, -6, 0), rotation=(1.5708, 0, 0))
    empty_scene.camera = bpy.context.active_object
    bpy.context.view_layer.objects.active = sphere
    sphere.select_set(True)
    return empty_scene


def av(extension):
    return extension.addon.availability


def shade_item(layout):
    return layout.one("operator", "shading_lab.shade")


def test_every_panel_and_menu_draws_only_real_properties(scene):
    s = scene.shading_lab
    combos = itertools.product(("FLAT", "GOURAUD", "PHONG"), ("VERTEX_COLORS", "TEXTURE", "RENDER"),
                               ("LECTURE", "PHYSICAL"), ("VISIBLE", "PICKED"), (0.0, 0.5))
    drawn = 0
    for mode, target, units, lights, ks in combos:
        s.mode, s.target, s.units, s.lights, s.ks = mode, target, units, lights, ks
        for cls in panels():
            layout = draw(cls)
            assert layout.items, cls.__name__
            if hasattr(cls, "draw_header_preset"):
                draw(cls, method="draw_header_preset")
            drawn += 1
    menu = draw(bpy.types.SHADINGLAB_MT_presets)
    assert len(menu.find("operator", "script.execute_preset")) >= 6
    assert drawn > 100


def test_main_panel_has_every_setting(scene):
    s = scene.shading_lab
    drawn = set()
    for target in ("VERTEX_COLORS", "TEXTURE", "RENDER"):
        s.target = target
        for name in ("SHADINGLAB_PT_main", "SHADINGLAB_PT_coefficients", "SHADINGLAB_PT_lights",
                     "SHADINGLAB_PT_output", "SHADINGLAB_PT_last_run"):
            drawn |= {i.name for i in draw(panel(name)).find("prop", data=s)}
    wanted = {"mode", "ka", "kd", "ks", "shininess", "base_color", "specular_color", "ambient_color",
              "specular_model", "normals", "attenuation", "units", "lights", "target", "live_update",
              "resolution", "margin", "supersample", "interpolation", "visibility", "attribute_name", "image_name",
              "kr", "reflection_depth"}
    assert wanted <= drawn, wanted - drawn
    header = draw(panel("SHADINGLAB_PT_main"), method="draw_header_preset")
    assert header.one("menu", "SHADINGLAB_MT_presets")


def test_per_light_intensity_and_use(scene, extension):
    s = scene.shading_lab
    lights = [o for o in scene.objects if o.type == "LIGHT"]
    s.lights = "VISIBLE"
    layout = draw(panel("SHADINGLAB_PT_lights"))
    for light in lights:
        assert layout.one("prop", "intensity", light.data.shading_lab).enabled
        assert not layout.one("prop", "use", light.data.shading_lab).enabled
    assert layout.has_label(av(extension).ALL_VISIBLE)
    s.lights = "PICKED"
    layout = draw(panel("SHADINGLAB_PT_lights"))
    for light in lights:
        assert layout.one("prop", "use", light.data.shading_lab).enabled
    assert not layout.has_label(av(extension).ALL_VISIBLE)


def test_phong_with_vertex_colours_is_greyed_with_the_reason(scene, extension):
    s = scene.shading_lab
    s.mode, s.target = "PHONG", "VERTEX_COLORS"
    layout = draw(panel("SHADINGLAB_PT_main"))
    assert not shade_item(layout).enabled
    assert layout.has_label(av(extension).PHONG_VERTEX)
    s.target = "TEXTURE"
    layout = draw(panel("SHADINGLAB_PT_main"))
    assert shade_item(layout).enabled
    assert not layout.has_label(av(extension).PHONG_VERTEX)


def test_specular_without_camera_is_greyed_with_the_reason(scene, extension):
    s = scene.shading_lab
    s.mode, s.target, s.ks = "GOURAUD", "VERTEX_COLORS", 0.5
    assert shade_item(draw(panel("SHADINGLAB_PT_main"))).enabled
    scene.camera = None
    layout = draw(panel("SHADINGLAB_PT_main"))
    assert not shade_item(layout).enabled
    assert layout.has_label(av(extension).NO_CAMERA)
    assert draw(panel("SHADINGLAB_PT_coefficients")).has_label(av(extension).NO_CAMERA)
    s.ks = 0.0
    layout = draw(panel("SHADINGLAB_PT_main"))
    assert shade_item(layout).enabled


def test_options_that_do_not_apply(scene, extension):
    a = av(extension)
    s = scene.shading_lab
    s.ks = 0.0
    coeff = draw(panel("SHADINGLAB_PT_coefficients"))
    for name in ("shininess", "specular_color", "specular_model"):
        assert not coeff.one("prop", name, s).enabled
    assert coeff.one("prop", "kd", s).enabled
    assert coeff.has_label(a.NO_SPECULAR)

    s.mode, s.units = "FLAT", "PHYSICAL"
    lights = draw(panel("SHADINGLAB_PT_lights"))
    assert not lights.one("prop", "normals", s).enabled and lights.has_label(a.FLAT_NORMALS)
    assert not lights.one("prop", "attenuation", s).enabled and lights.has_label(a.PHYSICAL_ATTENUATION)
    assert all(not i.enabled for i in lights.find("prop", "intensity"))
    assert lights.has_label(a.PHYSICAL_AREA) and lights.has_label(a.PHYSICAL_INTENSITY)
    assert len(lights.find("prop", "energy")) == 2
    s.mode, s.units = "GOURAUD", "LECTURE"
    lights = draw(panel("SHADINGLAB_PT_lights"))
    assert lights.one("prop", "normals", s).enabled and lights.one("prop", "attenuation", s).enabled
    assert not lights.has_label(a.PHYSICAL_AREA)

    s.kd = -1.0
    coeff = draw(panel("SHADINGLAB_PT_coefficients"))
    assert any("kd" in t.lower() for t in coeff.labels())
    assert not shade_item(draw(panel("SHADINGLAB_PT_main"))).enabled


def test_target_options(scene, extension):
    a = av(extension)
    s = scene.shading_lab
    s.target = "VERTEX_COLORS"
    out = draw(panel("SHADINGLAB_PT_output"))
    assert out.find("prop", "attribute_name", s) and not out.find("prop", "resolution", s)
    assert not out.one("prop", "interpolation", s).enabled and out.has_label(a.RENDER_ONLY)
    s.target = "TEXTURE"
    out = draw(panel("SHADINGLAB_PT_output"))
    assert out.find("prop", "resolution", s) and out.find("prop", "margin", s) and out.find("prop", "image_name", s)
    assert out.has_label(a.NO_UV) == (len(bpy.context.active_object.data.uv_layers) == 0)
    s.target, s.mode = "RENDER", "PHONG"
    out = draw(panel("SHADINGLAB_PT_output"))
    assert out.find("prop", "supersample", s) and out.one("prop", "interpolation", s).enabled
    assert out.find("prop", "visibility", s)
    s.mode = "FLAT"
    assert not draw(panel("SHADINGLAB_PT_output")).one("prop", "interpolation", s).enabled
    uvs = bpy.context.active_object.data.uv_layers
    while uvs:
        uvs.remove(uvs[0])
    s.target = "TEXTURE"
    assert draw(panel("SHADINGLAB_PT_output")).has_label(a.NO_UV)


def _sidebar():
    for area in bpy.context.screen.areas:
        if area.type == "VIEW_3D":
            return area, next(r for r in area.regions if r.type == "UI")
    pytest.skip("the startup screen has no 3D View")


def test_poll_messages_from_the_sidebar(scene, extension):
    a = av(extension)
    s = scene.shading_lab
    area, region = _sidebar()
    s.mode, s.target = "PHONG", "VERTEX_COLORS"
    with bpy.context.temp_override(area=area, region=region):
        assert not bpy.ops.shading_lab.shade.poll()
        with pytest.raises(RuntimeError, match="Phong is per pixel"):
            bpy.ops.shading_lab.shade()
    s.mode = "GOURAUD"
    scene.camera = None
    with bpy.context.temp_override(area=area, region=region):
        with pytest.raises(RuntimeError, match="needs a camera"):
            bpy.ops.shading_lab.shade()
    bpy.ops.object.select_all(action="DESELECT")
    bpy.context.view_layer.objects.active = None
    with pytest.raises(RuntimeError, match=a.NO_MESH):
        bpy.ops.shading_lab.shade()


def test_scripts_keep_their_overrides(scene):
    """Outside the sidebar the operator's own properties win over the scene
    settings, so poll does not refuse what the call would fix."""
    s = scene.shading_lab
    s.mode, s.target, s.ks = "PHONG", "VERTEX_COLORS", 0.5
    scene.camera = None
    assert bpy.ops.shading_lab.shade(mode="GOURAUD", ks=0.0) == {"FINISHED"}
    assert bpy.context.active_object.data.attributes.get("ShadingLab") is not None


def test_last_run_figures(scene):
    s = scene.shading_lab
    layout = draw(panel("SHADINGLAB_PT_last_run"))
    assert layout.has_label("Not shaded yet")
    s.mode, s.target = "GOURAUD", "VERTEX_COLORS"
    assert bpy.ops.shading_lab.shade() == {"FINISHED"}
    tris = len(bpy.context.active_object.data.loop_triangles) or s.last_triangles
    layout = draw(panel("SHADINGLAB_PT_last_run"))
    assert s.last_triangles == tris > 0
    assert layout.has_label(f"Triangles: {s.last_triangles:,}")
    assert layout.has_label("Time: ") and layout.has_label("Pixels: 0")
    s.last_warnings = "first warning; second warning"
    s.last_error = "something went wrong"
    layout = draw(panel("SHADINGLAB_PT_last_run"))
    assert layout.has_label("first warning") and layout.has_label("second warning")
    assert layout.has_label("something went wrong")


def test_progress_callback(scene, extension):
    progress = extension.addon.progress
    p = progress.Progress(bpy.context.window_manager, heavy=True, delay=0.0)
    with p:
        assert p(0.5) is True and p(2.0) is True and p("x") is True
    assert not p.started  # background mode: no window to show it in, nothing begun
    obj = bpy.context.active_object
    params = scene.shading_lab.to_params()
    assert not progress.looks_heavy(obj, params)
    assert progress.looks_heavy(obj, params.with_overrides(target="TEXTURE", resolution=4096))


def test_progress_begins_lazily_and_always_ends(scene, extension):
    """With a window (forced here: background mode has none to draw in) the
    indicator begins on the first call after the delay, and ends on exit."""
    progress = extension.addon.progress
    p = progress.Progress(bpy.context.window_manager, heavy=False, delay=0.0)
    p.enabled = True
    with p:
        assert not p.started
        p(0.25)
        assert p.started and p.last == 0.25
    assert not p.started
    slow = progress.Progress(bpy.context.window_manager, heavy=False, delay=3600.0)
    slow.enabled = True
    slow(0.5)
    assert not slow.started  # a quick shade never flashes a progress bar


def test_shade_operator_reports_progress(scene, extension, monkeypatch):
    progress = extension.addon.progress
    made = []

    class Recording(progress.Progress):
        def __init__(self, *args, **kw):
            super().__init__(*args, **kw)
            made.append(self)

    monkeypatch.setattr(progress, "Progress", Recording)
    assert bpy.ops.shading_lab.shade(mode="PHONG", target="TEXTURE", resolution=64) == {"FINISHED"}
    assert len(made) == 1 and made[0].calls > 0 and made[0].last == pytest.approx(1.0)
    assert not made[0].started


def test_material_settings_in_the_panel_and_the_material_tab(scene):
    from types import SimpleNamespace

    sphere = bpy.context.active_object
    side = draw(panel("SHADINGLAB_PT_material"))
    assert side.has_label("No material")
    mat = bpy.data.materials.new("Paint")
    sphere.data.materials.append(mat)
    s = mat.shading_lab
    names = {"use_scene_settings", "ka", "kd", "ks", "shininess", "specular_color", "kr", "base_color_from",
             "base_color", "attribute_name"}
    side = draw(panel("SHADINGLAB_PT_material"))
    assert names <= {i.name for i in side.find("prop", data=s)}
    assert not side.one("prop", "ka", data=s).enabled                  # scene settings on: greyed out
    assert side.has_label("scene's coefficients")
    s.use_scene_settings = False
    side = draw(panel("SHADINGLAB_PT_material"))
    assert side.one("prop", "ka", data=s).enabled
    assert not side.one("prop", "attribute_name", data=s).enabled     # only for Base Color From Attribute
    s.base_color_from = "ATTRIBUTE"
    assert draw(panel("SHADINGLAB_PT_material")).one("prop", "attribute_name", data=s).enabled
    s.base_color_from = "IMAGE"
    side = draw(panel("SHADINGLAB_PT_material"))                      # why there is no image:
    assert side.has_label("Base Color") or side.has_label("no Principled BSDF")   # nothing linked (4.5: no tree)
    tab = panel("SHADINGLAB_PT_material_properties")
    ctx = SimpleNamespace(material=mat)
    assert tab.poll(ctx) and not tab.poll(SimpleNamespace(material=None))
    assert names <= {i.name for i in draw(tab, context=ctx).find("prop", data=s)}

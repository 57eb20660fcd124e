"""Live relighting through the installed extension (addon.relight, addon.live).

A relight re-runs only the lighting over what the last live shade kept; it
must give what a shade from scratch gives with the same settings (the Shade
operator, with nothing kept): it runs the same lighting stage on the same
samples (equal within ``tolerances.REORDERED_SUM_RTOL``: BLAS may round a row by
its place in a block). Every cause of a rebuild must rebuild, and undo must
leave no stale buffer behind.
"""

import importlib
import math

import numpy as np
import bpy
import pytest

from conftest import EXTENSION_MODULE, image_pixels, read_attribute
from scenes import sphere_scene

TEXTURE_SIZE = 32
#: (target, mode) pairs that relight.
TARGETS = [("VERTEX_COLORS", "FLAT"), ("VERTEX_COLORS", "GOURAUD"),
           ("TEXTURE", "FLAT"), ("TEXTURE", "GOURAUD"), ("TEXTURE", "PHONG"),
           ("RENDER", "FLAT"), ("RENDER", "GOURAUD"), ("RENDER", "PHONG")]
RENDER_SIZE = (40, 30)


@pytest.fixture
def mods(extension):
    live = importlib.import_module(EXTENSION_MODULE + ".addon.live")
    relight = importlib.import_module(EXTENSION_MODULE + ".addon.relight")
    live.cancel()
    live.free()
    yield live, relight
    live.cancel()
    live.free()


@pytest.fixture
def scene(empty_scene, mods):
    sphere_scene(segments=12, rings=6)
    s = empty_scene.shading_lab
    s.resolution, s.margin = TEXTURE_SIZE, 2
    r = empty_scene.render
    (r.resolution_x, r.resolution_y), r.resolution_percentage = RENDER_SIZE, 100
    s.ks, s.shininess = 0.5, 12.0
    s.live_update = True            # (with it off, a setting change frees what is kept)
    mods[0].cancel()
    return empty_scene


def sphere():
    return bpy.data.objects["Sphere"]


def result(target):
    if target == "TEXTURE":
        return image_pixels("ShadingLab Sphere").copy()
    if target == "RENDER":
        return image_pixels("ShadingLab Render").copy()
    return read_attribute(sphere().data).copy()


def live_shade(scene, mods):
    """One live shade, as the timer runs it; returns its kind."""
    live = mods[0]
    live.cancel()
    assert live.reshade_now(scene) is not None, scene.shading_lab.last_error
    return live.state.last_kind


def from_scratch(scene, mods, target):
    """The same settings shaded by the Shade operator with nothing kept."""
    mods[0].free()
    live_on = scene.shading_lab.live_update
    scene.shading_lab.live_update = False
    assert bpy.ops.shading_lab.shade() == {"FINISHED"}
    scene.shading_lab.live_update = live_on
    mods[0].cancel()
    return result(target)


def assert_same(relit, fresh):
    tol = importlib.import_module(EXTENSION_MODULE + ".lib_shading.tolerances").REORDERED_SUM_RTOL
    np.testing.assert_allclose(relit, fresh, rtol=tol, atol=tol)


def set_target(scene, target, mode):
    s = scene.shading_lab
    s.target, s.mode = target, mode


def _light(name):
    return bpy.data.objects[name]


#: Every kind of change that is a relight (issue list): a setter each.
CHANGES = {
    "ka": lambda s: setattr(s.shading_lab, "ka", 0.35),
    "kd": lambda s: setattr(s.shading_lab, "kd", 0.3),
    "ks": lambda s: setattr(s.shading_lab, "ks", 0.9),
    "shininess": lambda s: setattr(s.shading_lab, "shininess", 3.0),
    "base_color": lambda s: setattr(s.shading_lab, "base_color", (0.2, 0.8, 0.3)),
    "specular_color": lambda s: setattr(s.shading_lab, "specular_color", (0.9, 0.2, 0.2)),
    "ambient_color": lambda s: setattr(s.shading_lab, "ambient_color", (0.1, 0.1, 0.9)),
    "specular_model": lambda s: setattr(s.shading_lab, "specular_model", "BLINN"),
    "attenuation": lambda s: setattr(s.shading_lab, "attenuation", "INVERSE_SQUARE"),
    "units": lambda s: setattr(s.shading_lab, "units", "PHYSICAL"),
    "light_intensity": lambda s: setattr(_light("Point").data.shading_lab, "intensity", 2.5),
    "light_color": lambda s: setattr(_light("Point").data, "color", (0.2, 0.4, 1.0)),
    "light_position": lambda s: setattr(_light("Point"), "location", (-3.0, -1.0, 1.0)),
    "light_direction": lambda s: setattr(_light("Sun"), "rotation_euler", (math.radians(-50), 0.3, 0.0)),
    "camera_texture": lambda s: setattr(s.camera, "location", (4.0, -3.0, -1.0)),
}


@pytest.mark.parametrize("change", sorted(CHANGES))
def test_every_change_relights_and_equals_a_shade_from_scratch(scene, mods, change):
    live, relight = mods
    for target, mode in TARGETS:
        if change == "camera_texture" and target != "TEXTURE":
            continue
        set_target(scene, target, mode)
        assert live_shade(scene, mods) == "rebuild"
        before = result(target)
        assert relight.kept_bytes() > 0
        CHANGES[change](scene)
        bpy.context.view_layer.update()
        assert live_shade(scene, mods) == "relight", (target, mode)
        relit = result(target)
        fresh = from_scratch(scene, mods, target)
        assert not np.allclose(relit, before), (target, mode, "the change does not show")
        assert_same(relit, fresh)
        # Back to the start for the next target (undo the change by re-reading the defaults).
        _reset(scene)


def _reset(scene):
    s = scene.shading_lab
    for name in ("ka", "kd", "ks", "shininess", "base_color", "specular_color", "ambient_color",
                 "specular_model", "attenuation", "units"):
        s.property_unset(name)
    s.ks, s.shininess = 0.5, 12.0
    _light("Point").data.shading_lab.intensity = 0.8
    _light("Point").data.color = (1.0, 0.9, 0.8)
    _light("Point").location = (2.0, -2.5, 3.0)
    _light("Sun").rotation_euler = (math.radians(40), math.radians(-30), 0)
    scene.camera.location = (0, -6, 2)
    bpy.context.view_layer.update()


def test_a_relight_writes_in_place_and_does_not_pack(scene, mods):
    live, relight = mods
    set_target(scene, "TEXTURE", "PHONG")
    assert live_shade(scene, mods) == "rebuild"
    img = bpy.data.images["ShadingLab Sphere"]
    pointer = img.as_pointer()
    scene.shading_lab.kd = 0.25
    assert live_shade(scene, mods) == "relight"
    img = bpy.data.images["ShadingLab Sphere"]
    assert img.as_pointer() == pointer and img.packed_file is None
    assert scene.shading_lab.last_pixels == relight.state.kept.data.n_samples > 0


# --------------------------------------------------------------------------- rebuilds


def _edit_mesh(scene):
    sphere().data.vertices[3].co.z += 0.3
    sphere().data.update()


def _add_modifier(scene):
    mod = sphere().modifiers.new("Smooth", "SMOOTH")
    mod.factor, mod.iterations = 1.0, 3


def _change_uv(scene):
    uv = sphere().data.uv_layers.active.data
    co = np.empty(len(uv) * 2, np.float32)
    uv.foreach_get("uv", co)
    uv.foreach_set("uv", co * 0.8 + 0.1)
    sphere().data.update()


def _resolution(scene):
    scene.shading_lab.resolution = TEXTURE_SIZE // 2


def _mode(scene):
    scene.shading_lab.mode = "GOURAUD"


def _normals(scene):
    scene.shading_lab.normals = "MEAN"


def _move_object(scene):
    sphere().location.x += 0.4


REBUILDS = {"mesh_edit": _edit_mesh, "modifier": _add_modifier, "uv_map": _change_uv, "resolution": _resolution,
            "mode": _mode, "normals": _normals, "object_moved": _move_object}


@pytest.mark.parametrize("cause", sorted(REBUILDS))
def test_each_rebuild_cause_rebuilds_and_the_result_is_right(scene, mods, cause):
    live, relight = mods
    target = "TEXTURE"
    set_target(scene, target, "PHONG" if cause != "mode" else "FLAT")
    assert live_shade(scene, mods) == "rebuild"
    scene.shading_lab.kd = 0.4
    assert live_shade(scene, mods) == "relight"
    old = relight.state.kept
    REBUILDS[cause](scene)
    bpy.context.view_layer.update()
    assert live_shade(scene, mods) == "rebuild"
    assert relight.state.kept is not old and not old.matches(relight.state.kept.key)
    rebuilt = result(target)
    assert live_shade(scene, mods) == "relight"           # kept again
    assert_same(result(target), rebuilt)
    assert_same(rebuilt, from_scratch(scene, mods, target))


def test_vertex_colours_rebuild_on_a_mesh_edit(scene, mods):
    live, relight = mods
    set_target(scene, "VERTEX_COLORS", "GOURAUD")
    assert live_shade(scene, mods) == "rebuild"
    assert live_shade(scene, mods) == "relight"
    _edit_mesh(scene)
    bpy.context.view_layer.update()
    assert live_shade(scene, mods) == "rebuild"
    assert_same(result("VERTEX_COLORS"), from_scratch(scene, mods, "VERTEX_COLORS"))


def _move_camera(scene):
    scene.camera.location = (1.5, -5.5, 2.5)


def _render_size(scene):
    scene.render.resolution_percentage = 50


def _supersample(scene):
    scene.shading_lab.supersample = 2


def _move_other_object(scene):
    bpy.data.objects["Cube"].location.x += 0.5


@pytest.mark.parametrize("cause", ["camera", "size", "supersample", "occluder"])
def test_a_render_rebuilds_when_what_it_sees_changes(scene, mods, cause):
    live, relight = mods
    bpy.ops.mesh.primitive_cube_add(size=0.6, location=(0.8, -1.5, 0.3))    # partly in front of the sphere
    bpy.context.view_layer.objects.active = sphere()
    set_target(scene, "RENDER", "PHONG")
    assert live_shade(scene, mods) == "rebuild"
    scene.shading_lab.ks = 0.2
    assert live_shade(scene, mods) == "relight"
    before = result("RENDER")
    {"camera": _move_camera, "size": _render_size, "supersample": _supersample,
     "occluder": _move_other_object}[cause](scene)
    bpy.context.view_layer.update()
    assert live_shade(scene, mods) == "rebuild"
    after = result("RENDER")
    assert after.shape != before.shape or not np.allclose(after, before)
    assert_same(after, from_scratch(scene, mods, "RENDER"))


# --------------------------------------------------------------------------- freeing


def test_freed_when_live_turns_off_another_object_is_active_or_a_file_loads(scene, mods):
    live, relight = mods
    s = scene.shading_lab
    set_target(scene, "TEXTURE", "PHONG")
    s.live_update = True
    assert live.process_pending() and relight.kept_bytes() > 0
    s.live_update = False
    assert relight.kept_bytes() == 0

    s.live_update = True
    assert live.process_pending() and relight.kept_bytes() > 0
    bpy.ops.mesh.primitive_cube_add(location=(5, 0, 0))     # becomes the active object
    bpy.context.view_layer.update()
    assert relight.kept_bytes() == 0

    bpy.context.view_layer.objects.active = sphere()
    bpy.context.view_layer.update()
    assert live.process_pending() and relight.kept_bytes() > 0
    bpy.ops.wm.read_homefile(use_empty=True)
    assert relight.kept_bytes() == 0


def test_the_panel_reports_the_kept_memory(scene, mods):
    from layout_recorder import draw

    live, relight = mods
    set_target(scene, "TEXTURE", "PHONG")
    live_shade(scene, mods)
    kept = relight.kept_bytes()
    # The image (16 B per texel) and the samples, at least 28 B per covered texel.
    assert kept >= TEXTURE_SIZE ** 2 * 16 + scene.shading_lab.last_pixels * 28
    layout = draw(bpy.types.SHADINGLAB_PT_last_run)
    assert layout.has_label(f"Kept for relighting: {kept / 2**20:.1f} MB")
    live.free()
    assert not draw(bpy.types.SHADINGLAB_PT_last_run).has_label("Kept for relighting")


# --------------------------------------------------------------------------- undo


@pytest.mark.parametrize("target,mode", [("VERTEX_COLORS", "GOURAUD"), ("TEXTURE", "PHONG")])
def test_undo_after_a_relight_gives_back_the_earlier_result(scene, mods, target, mode):
    live, relight = mods
    s = scene.shading_lab
    set_target(scene, target, mode)
    s.live_update = True
    assert live.process_pending()
    earlier = result(target)
    bpy.ops.ed.undo_push(message="shaded")
    s.kd = 0.2                                   # as dragging Kd in the panel: a step, then the relight
    bpy.ops.ed.undo_push(message="Kd")
    assert live.process_pending() and live.state.last_kind == "relight"
    assert not np.allclose(result(target), earlier)

    assert bpy.ops.ed.undo() == {"FINISHED"}
    scene = bpy.context.scene                    # every ID reference is stale after an undo
    assert scene.shading_lab.kd == pytest.approx(0.7)
    assert relight.kept_bytes() == 0             # nothing stale is kept
    if live.pending() is not None:               # undo asks for a re-shade of what it restored
        assert live.process_pending() and live.state.last_kind == "rebuild"
    assert_same(result(target), earlier)


def test_vertex_colours_on_a_companion_object_relight(scene, mods):
    """A modifier that changes the topology puts vertex colours on a
    companion object; a relight writes there too."""
    live, relight = mods
    sphere().modifiers.new("Subdivision", "SUBSURF").levels = 1
    bpy.context.view_layer.update()
    set_target(scene, "VERTEX_COLORS", "GOURAUD")
    assert live_shade(scene, mods) == "rebuild"
    scene.shading_lab.kd = 0.25
    assert live_shade(scene, mods) == "relight"
    companion = bpy.data.objects["ShadingLab Sphere"]
    relit = read_attribute(companion.data).copy()
    live.free()
    scene.shading_lab.live_update = False
    assert bpy.ops.shading_lab.shade() == {"FINISHED"}
    assert_same(relit, read_attribute(bpy.data.objects["ShadingLab Sphere"].data))


@pytest.mark.parametrize("target, mode", [("TEXTURE", "PHONG"), ("VERTEX_COLORS", "GOURAUD")])
def test_reflections_in_a_texture_or_vertex_colours_shade_in_full(scene, mods, target, mode):
    """A relight has no mirror rays: with Kr > 0 a live update of the
    texture or vertex colours is a full shade (and equals one from scratch);
    back at Kr = 0 it is kept and relit again."""
    set_target(scene, target, mode)
    assert live_shade(scene, mods) == "rebuild"
    scene.shading_lab.kr = 0.5
    assert live_shade(scene, mods) == "full"
    assert scene.shading_lab.last_rays.startswith("Mirror rays") or "mirror rays" in scene.shading_lab.last_rays
    assert_same(result(target), from_scratch(scene, mods, target))
    scene.shading_lab.kr = 0.0
    assert live_shade(scene, mods) == "rebuild"
    scene.shading_lab.kd = 0.25
    assert live_shade(scene, mods) == "relight"

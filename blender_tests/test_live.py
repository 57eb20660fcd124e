"""Live update through its real paths: a light is moved, the depsgraph is
evaluated (Blender calls the add-on's ``depsgraph_update_post`` handler),
and the scheduled re-shade is run with ``live.process_pending`` (what the
timer calls; timers do not fire without Blender's event loop)."""

import numpy as np
import bpy
import pytest


@pytest.fixture
def live(extension):
    module = extension.addon.live
    module.cancel()
    budgets = dict(module.BUDGETS)
    yield module
    module.cancel()
    module.free()
    module.BUDGETS.update(budgets)


@pytest.fixture
def scene(empty_scene, live):
    bpy.ops.mesh.primitive_uv_sphere_add(segments=24, ring_count=12)
    sphere = bpy.context.active_object
    bpy.ops.object.light_add(type="POINT", location=(4, -4, 3))
    bpy.ops.object.camera_add(location=(0, -8, 0), rotation=(1.5708, 0, 0))
    empty_scene.camera = bpy.context.active_object
    bpy.context.view_layer.objects.active = sphere
    s = empty_scene.shading_lab
    s.mode, s.target = "GOURAUD", "VERTEX_COLORS"
    assert bpy.ops.shading_lab.shade() == {"FINISHED"}
    bpy.context.view_layer.update()
    live.cancel()
    return empty_scene


def colours(obj):
    attr = obj.data.attributes["ShadingLab"]
    out = np.empty(len(attr.data) * 4, dtype=np.float32)
    attr.data.foreach_get("color", out)
    return out.reshape(-1, 4)


def extension_relight(live):
    import importlib

    return importlib.import_module(live.__name__.rsplit(".", 1)[0] + ".relight")


def handler_registered(live):
    return live.on_depsgraph_update in bpy.app.handlers.depsgraph_update_post


def test_handler_is_registered_and_persistent(live):
    assert handler_registered(live)
    assert "_bpy_persistent" in live.on_depsgraph_update.__dict__  # what @persistent sets


def test_moving_a_light_reshades(scene, live):
    sphere = bpy.data.objects["Sphere"]
    before = colours(sphere)
    scene.shading_lab.live_update = True
    live.cancel()  # turning live on schedules a shade; start from nothing pending
    bpy.data.objects["Point"].location = (-4, -4, 3)
    bpy.context.view_layer.update()        # Blender calls the depsgraph handler
    assert live.pending() == scene.name
    assert live.process_pending() is True
    after = colours(sphere)
    assert np.abs(after - before).max() > 0.05
    # Our own write is not a change: the next evaluation schedules nothing.
    bpy.context.view_layer.update()
    assert live.pending() is None
    # ... and the result equals a fresh shade at the new light position.
    live.cancel()
    scene.shading_lab.live_update = False
    assert bpy.ops.shading_lab.shade() == {"FINISHED"}
    assert np.allclose(colours(sphere), after, atol=1e-6)


def test_setting_change_and_camera_move_schedule(scene, live):
    s = scene.shading_lab
    s.live_update = True
    assert live.pending() == scene.name  # switching it on shades once
    live.cancel()
    before = colours(bpy.data.objects["Sphere"])
    s.kd = 0.3                                 # property update callback
    assert live.pending() == scene.name
    assert live.process_pending()
    assert not np.allclose(colours(bpy.data.objects["Sphere"]), before)
    bpy.context.view_layer.update()
    live.cancel()
    scene.camera.location.x += 1.0
    bpy.context.view_layer.update()
    assert live.pending() == scene.name


def test_nothing_happens_when_live_is_off(scene, live):
    sphere = bpy.data.objects["Sphere"]
    before = colours(sphere)
    assert not scene.shading_lab.live_update
    bpy.data.objects["Point"].location = (-4, -4, 3)
    bpy.context.view_layer.update()
    scene.shading_lab.kd = 0.2
    assert live.pending() is None
    assert live.process_pending() is False
    assert np.array_equal(colours(sphere), before)


def test_errors_are_recorded_never_raised(scene, live):
    s = scene.shading_lab
    s.live_update = True
    live.cancel()
    s.kd = -1.0                                # out of range: rejected, not clamped
    bpy.data.objects["Point"].location.z += 1
    bpy.context.view_layer.update()            # the handler runs inside Blender: must not raise
    assert live.pending() == scene.name
    assert live.process_pending() is True      # nor does the re-shade
    assert "kd" in s.last_error.lower()
    # The handler itself, given nonsense, records nothing and raises nothing.
    live.on_depsgraph_update(scene, None)
    live.on_depsgraph_update(None, None)
    # Fixed, the next change shades again and clears the error.
    s.kd = 0.7
    assert live.process_pending() is True
    assert s.last_error == ""


def test_not_reentrant(scene, live):
    s = scene.shading_lab
    s.live_update = True
    live.cancel()
    live.state.running = True
    try:
        s.kd = 0.4
        bpy.data.objects["Point"].location.x += 1
        bpy.context.view_layer.update()
        assert live.pending() is None
        assert live.reshade_now(scene) is None
    finally:
        live.state.running = False


def test_backs_off_when_relights_are_over_budget(scene, live):
    s = scene.shading_lab
    s.live_update = True
    live.BUDGETS["VERTEX_COLORS"] = 0.0        # any relight is now too slow
    assert live.process_pending() is True      # the first shade builds what is kept: it may be slow
    assert live.state.last_kind == "rebuild" and s.live_update
    for _ in range(live.OVER_BUDGET_OF - 1):   # a slow relight or two are forgiven
        bpy.data.objects["Point"].location.x += 1
        bpy.context.view_layer.update()
        assert live.process_pending() is True
        assert live.state.last_kind == "relight" and s.live_update
    bpy.data.objects["Point"].location.x += 1
    bpy.context.view_layer.update()
    assert live.process_pending() is True
    assert s.live_update is False
    assert "Live update turned off" in s.last_error and "0.00 s budget" in s.last_error
    assert "lighter mesh" in s.last_error      # what to lower
    assert extension_relight(live).kept_bytes() == 0
    # Off now: further moves schedule nothing.
    bpy.data.objects["Point"].location.x += 1
    bpy.context.view_layer.update()
    assert live.pending() is None


def test_timer_is_debounced(scene, live):
    s = scene.shading_lab
    s.live_update = True
    assert bpy.app.timers.is_registered(live._on_timer)
    remaining = live._on_timer()               # called early: waits again, runs nothing
    assert remaining is not None and 0 < remaining <= live.DEBOUNCE
    assert live.pending() == scene.name
    live.state.due = 0.0
    assert live._on_timer() is None            # due: runs, and does not repeat
    assert live.pending() is None


@pytest.mark.parametrize("setting, value", [("resolution", 32), ("margin", 2), ("supersample", 2)])
def test_a_size_setting_change_reshades_at_the_new_size(scene, live, setting, value):
    # Resolution, margin and supersampling have their live callback too: the
    # change schedules a shade, which rebuilds what is kept at the new size.
    s = scene.shading_lab
    s.target = "RENDER" if setting == "supersample" else "TEXTURE"
    s.mode = "PHONG"
    s.resolution, s.margin, s.supersample = 64, 0, 1
    s.live_update = True
    assert live.process_pending()
    name = "ShadingLab Render" if s.target == "RENDER" else next(
        i.name for i in bpy.data.images if i.name.startswith("ShadingLab") and i.name != "ShadingLab Render")
    before = np.empty(len(bpy.data.images[name].pixels), np.float32)
    bpy.data.images[name].pixels.foreach_get(before)
    live.cancel()
    setattr(s, setting, value)
    assert live.pending() == scene.name
    assert live.process_pending()
    img = bpy.data.images[name]
    if setting == "resolution":
        assert tuple(img.size) == (32, 32)
    else:
        after = np.empty(len(img.pixels), np.float32)
        img.pixels.foreach_get(after)
        assert after.shape == before.shape and not np.array_equal(after, before)
    assert s.last_error == ""

"""In the real program with a window: sets up the window's state for the
window tests (real_blender_tests/test_real_window.py) and answers their
questions. It never presses a button: the tests do, with real X events.

blender --python window_driver.py -- CONTROL_DIR

At start it makes the scene (a UV sphere, a point light and a sun, the
startup file's camera), opens the 3D View's sidebar on the Shading Lab tab and
makes the 3D View the whole window's main area. Then, on a timer, it runs each
``CONTROL_DIR/cmd-N.py`` in turn (a Python snippet; ``result`` and the helpers
below are in its namespace) and writes ``CONTROL_DIR/done-N.json``:
``{"result": ..., "error": traceback or null}``, after the window has drawn.
"""

import json
import math
import os
import sys
import traceback

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "blender_tests"))

CONTROL = sys.argv[sys.argv.index("--") + 1]
state = {"next": 0}


def view3d():
    """The 3D View area, its sidebar (UI) region and its main region."""
    for area in bpy.context.window_manager.windows[0].screen.areas:
        if area.type == "VIEW_3D":
            ui = next(r for r in area.regions if r.type == "UI")
            main = next(r for r in area.regions if r.type == "WINDOW")
            return area, ui, main
    raise RuntimeError("no 3D View in the window")


def rect(region_or_area):
    r = region_or_area
    return {"x": r.x, "y": r.y, "width": r.width, "height": r.height}


def geometry():
    """Where things are, in window pixels, y from the bottom (Blender's)."""
    win = bpy.context.window_manager.windows[0]
    area, ui, main = view3d()
    status = [a for a in win.screen.areas if a.type == "STATUSBAR"]
    return {"window": {"width": win.width, "height": win.height}, "area": rect(area), "sidebar": rect(ui),
            "viewport": rect(main), "sidebar_category": getattr(ui, "active_panel_category", None),
            "statusbar": rect(status[0]) if status else None,
            "ui_scale": bpy.context.preferences.system.ui_scale}


def expected_labels():
    """What the layout recorder (blender_tests/layout_recorder.py) records
    for every Shading Lab panel, drawn in the sidebar's context (so that the
    add-on wraps its messages for the sidebar's real width): panel titles,
    labels, and the text of props and operators."""
    from layout_recorder import draw

    win = bpy.context.window_manager.windows[0]
    area, ui, _ = view3d()
    found = {}
    panels = [c for c in bpy.types.Panel.__subclasses__()
              if getattr(c, "bl_category", "") == "Shading Lab" and c.is_registered]
    with bpy.context.temp_override(window=win, area=area, region=ui):
        for cls in panels:
            if hasattr(cls, "poll") and not cls.poll(bpy.context):
                continue
            layout = draw(cls, bpy.context)
            texts = [cls.bl_label]
            for item in layout.walk():
                if item.kind == "label":
                    texts.append(item.name)
                elif item.kind in ("operator", "prop") and item.kwargs.get("text"):
                    texts.append(item.kwargs["text"])
            found[cls.__name__] = {"label": cls.bl_label, "parent": getattr(cls, "bl_parent_id", ""),
                                   "texts": [t for t in texts if t.strip()]}
    return found


def set_mode(mode, target):
    s = bpy.context.scene.shading_lab
    s.mode, s.target = mode, target
    undo_push("Shading Lab mode and target")
    redraw()


def undo_push(message):
    """An undo step, as a user's own edit in the window makes one (changes
    made from here make none)."""
    win = bpy.context.window_manager.windows[0]
    area, _, main = view3d()
    with bpy.context.temp_override(window=win, area=area, region=main):
        bpy.ops.ed.undo_push(message=message)


def redraw():
    for area in bpy.context.window_manager.windows[0].screen.areas:
        area.tag_redraw()


def setup():
    scene = bpy.context.scene
    for obj in list(scene.objects):
        if obj.type == "MESH":
            bpy.data.objects.remove(obj)
    import scenes

    sphere = scenes.add_uv_sphere(segments=24, rings=12)
    for obj in scene.objects:
        if obj.type == "LIGHT":
            bpy.data.objects.remove(obj)
    scenes.add_light("POINT", location=(2.0, -2.5, 3.0), intensity=0.8)
    scenes.add_light("SUN", rotation=(math.radians(40), math.radians(-30), 0), intensity=0.5)
    bpy.context.view_layer.objects.active = sphere
    sphere.select_set(True)
    scene.view_settings.view_transform = "AgX" if "AgX" in {
        i.identifier for i in scene.view_settings.bl_rna.properties["view_transform"].enum_items} else "Filmic"
    area, ui, main = view3d()
    space = area.spaces.active
    space.show_region_ui = True
    space.shading.type = "SOLID"
    # The view from the camera's side, close enough for the sphere to fill a good part.
    r3d = space.region_3d
    r3d.view_perspective = "PERSP"
    r3d.view_location = (0, 0, 0)
    r3d.view_distance = 7.0
    from mathutils import Euler

    r3d.view_rotation = Euler((math.radians(75), 0, 0)).to_quaternion()
    win = bpy.context.window_manager.windows[0]
    with bpy.context.temp_override(window=win, area=area):
        bpy.ops.screen.screen_full_area()
    bpy.app.timers.register(select_tab, first_interval=0.5)
    bpy.app.timers.register(poll, first_interval=1.0)


def select_tab():
    _, ui, _ = view3d()
    try:
        ui.active_panel_category = "Shading Lab"
    except (AttributeError, TypeError) as err:
        print("window_driver: cannot select the tab:", err)
    undo_push("Scene set up")
    redraw()
    return None


def poll():
    n = state["next"]
    cmd = os.path.join(CONTROL, f"cmd-{n}.py")
    if not os.path.exists(cmd):
        return 0.1
    env = {"bpy": bpy, "result": None, "geometry": geometry, "expected_labels": expected_labels,
           "set_mode": set_mode, "view3d": view3d, "redraw": redraw, "undo_push": undo_push}
    error = None
    try:
        with open(cmd, encoding="utf-8") as f:
            exec(compile(f.read(), cmd, "exec"), env)
    except Exception:
        error = traceback.format_exc()
    state["next"] = n + 1
    redraw()
    # Answer after two more timer turns, so the window has drawn the change.
    state["answer"] = (n, env.get("result"), error, 2)
    bpy.app.timers.register(answer, first_interval=0.3)
    return None


def answer():
    n, result, error, left = state["answer"]
    if left > 0:
        state["answer"] = (n, result, error, left - 1)
        redraw()
        return 0.3
    tmp = os.path.join(CONTROL, f".done-{n}.json")
    with open(tmp, "w", encoding="utf-8") as f:
        json.dump({"result": result, "error": error}, f, default=str)
    os.replace(tmp, os.path.join(CONTROL, f"done-{n}.json"))
    bpy.app.timers.register(poll, first_interval=0.1)
    return None


bpy.app.timers.register(setup, first_interval=0.5)

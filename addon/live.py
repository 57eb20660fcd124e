"""Live update: re-shade the active object when settings or the scene change.

Two ways in, one way out:

- a setting's update callback (``properties._live_update``) calls
  :func:`on_setting_changed`;
- a ``@persistent`` ``depsgraph_update_post`` handler,
  :func:`on_depsgraph_update`, notices a light, camera or the active object
  being moved or edited.

Both only *schedule* (:func:`schedule`): a ``bpy.app.timers`` timer fires
``DEBOUNCE`` seconds after the last change and calls
:func:`process_pending`, which calls :func:`reshade_now`. The tests call
:func:`process_pending` themselves (timers do not run without Blender's event
loop), which is the same path the timer takes.

Rules:

- never re-entrant: while a shade runs, handlers and callbacks are ignored
  (the shade itself evaluates the depsgraph, which calls the handler);
- our own write (the attribute, the last-run figures) is not a change: the
  handler call that follows a live shade ignores the shaded object and
  mesh, and Scene, Image and Material updates never count;
- never raises inside the handler or the timer: errors go to
  ``scene.shading_lab.last_error``;
- backs off: a shade slower than ``BUDGET`` seconds turns live update off,
  with the reason in ``last_error``.
"""

from __future__ import annotations

import time

import bpy
from bpy.app.handlers import persistent

from ..lib_shading.lighting import ShadingError

#: Seconds to wait after the last change before re-shading.
DEBOUNCE = 0.1
#: A live shade slower than this (seconds) turns live update off.
BUDGET = 0.2


class _State:
    pending_scene = None   # name of the scene waiting for a re-shade
    due = 0.0              # time.monotonic() at which it may run
    running = False        # a shade is under way (re-entrancy guard)
    ignore = frozenset()   # ID names whose next update is our own write
    last_result = None     # the last live ShadeResult (for tests and the UI)


state = _State()


def hold(on: bool) -> None:
    """Hold live update off (``True``) while a Shade runs modally in the UI
    (its bake in a worker thread), then let it go (``False``)."""
    state.running = bool(on)
    if on:
        cancel()


def pending():
    """The name of the scene waiting for a live re-shade, or None."""
    return state.pending_scene


def _record_error(scene, message: str) -> None:
    try:
        scene.shading_lab.last_error = message[:1000]
    except Exception:  # never raise from a handler, not even here
        pass


def schedule(scene) -> None:
    """Ask for a re-shade of ``scene``'s active object in ``DEBOUNCE`` s."""
    if state.running:
        return
    state.pending_scene = scene.name
    state.due = time.monotonic() + DEBOUNCE
    try:
        if not bpy.app.timers.is_registered(_on_timer):
            bpy.app.timers.register(_on_timer, first_interval=DEBOUNCE)
    except Exception as err:
        _record_error(scene, f"live update could not start its timer: {err}")


def cancel() -> None:
    state.pending_scene = None
    try:
        if bpy.app.timers.is_registered(_on_timer):
            bpy.app.timers.unregister(_on_timer)
    except Exception:
        pass


def on_setting_changed(context):
    """Property update callback: schedule a re-shade if live update is on."""
    try:
        scene = getattr(context, "scene", None)
        if scene is None or state.running or not scene.shading_lab.live_update:
            return
        schedule(scene)
    except Exception as err:
        if scene is not None:
            _record_error(scene, f"live update: {type(err).__name__}: {err}")


def _relevant(scene, depsgraph, ignore) -> bool:
    """Whether this depsgraph update should re-shade the active object."""
    view_layer = depsgraph.view_layer
    active = view_layer.objects.active if view_layer is not None else None
    if active is None or active.type != "MESH":
        return False
    every_mesh = scene.shading_lab.target == "RENDER"  # other meshes occlude in renders
    for update in depsgraph.updates:
        id_ = update.id
        name = getattr(id_, "name", None)
        if name in ignore:
            continue
        if isinstance(id_, bpy.types.Object):
            if id_.type in {"LIGHT", "CAMERA"}:
                return True
            if id_.type == "MESH" and (name == active.name or every_mesh):
                return True
        elif isinstance(id_, (bpy.types.Light, bpy.types.Camera)):
            return True
        elif isinstance(id_, bpy.types.Mesh) and (every_mesh or name == active.data.name):
            return True
    return False


@persistent
def on_depsgraph_update(scene, depsgraph):
    """``depsgraph_update_post``: schedule a re-shade when something that the
    shade depends on moved or changed. Never raises."""
    try:
        if state.running:
            return
        ignore, state.ignore = state.ignore, frozenset()
        settings = getattr(scene, "shading_lab", None)
        if settings is None or not settings.live_update:
            return
        if _relevant(scene, depsgraph, ignore):
            schedule(scene)
    except Exception as err:
        _record_error(scene, f"live update: {type(err).__name__}: {err}")


def _on_timer():
    try:
        remaining = state.due - time.monotonic()
        if remaining > 0:
            return remaining
        process_pending()
    except Exception:  # process_pending records its errors; this is a last resort
        pass
    return None


def process_pending(scene=None) -> bool:
    """Run the scheduled re-shade now (what the timer does). Returns True if
    there was one. ``scene``: only if it is the one pending."""
    name = state.pending_scene
    if name is None or (scene is not None and scene.name != name):
        return False
    state.pending_scene = None
    target = bpy.data.scenes.get(name)
    if target is None or not target.shading_lab.live_update:
        return False
    reshade_now(target)
    return True


def _context_for(scene):
    """A context whose ``scene`` is ``scene`` (the window showing it, if any)."""
    wm = bpy.context.window_manager
    for window in (wm.windows if wm is not None else ()):
        if window.scene == scene:
            return {"window": window, "scene": scene, "view_layer": window.view_layer}
    return {"scene": scene}


def reshade_now(scene):
    """Re-shade ``scene``'s active object with its settings, as live update
    does. Returns the :class:`ShadeResult`, or None on an error (kept in
    ``last_error``). Never raises; not re-entrant."""
    from . import shade

    if state.running:
        return None
    state.running = True
    settings = scene.shading_lab
    obj = None
    try:
        override = _context_for(scene)
        with bpy.context.temp_override(**override):
            context = bpy.context
            view_layer = override.get("view_layer") or context.view_layer
            obj = shade.pick_object(scene, view_layer, None)
            params = settings.to_params()
            t0 = time.perf_counter()
            result = shade.shade_object(context, obj, params)
            elapsed = time.perf_counter() - t0
        state.last_result = result
        if elapsed > BUDGET:
            settings.live_update = False
            settings.last_error = (
                f"Live update turned off: shading '{obj.name}' took {elapsed:.2f} s, more than the "
                f"interactive budget of {BUDGET:.2f} s. Use the Shade button, a lighter mesh, or a smaller "
                "resolution, then turn Live Update on again."
            )
        return result
    except ShadingError as err:
        settings.last_error = f"Live update: {err}"
    except Exception as err:
        settings.last_error = f"Live update failed: {type(err).__name__}: {err}"
    finally:
        if obj is not None:
            names = {obj.name, f"ShadingLab {obj.name}"}
            if obj.data is not None:
                names.add(obj.data.name)
            state.ignore = frozenset(names)
        state.running = False
    return None


@persistent
def _on_load_pre(*_args):
    cancel()
    state.ignore = frozenset()
    state.running = False


def register():
    if on_depsgraph_update not in bpy.app.handlers.depsgraph_update_post:
        bpy.app.handlers.depsgraph_update_post.append(on_depsgraph_update)
    if _on_load_pre not in bpy.app.handlers.load_pre:
        bpy.app.handlers.load_pre.append(_on_load_pre)


def unregister():
    cancel()
    if on_depsgraph_update in bpy.app.handlers.depsgraph_update_post:
        bpy.app.handlers.depsgraph_update_post.remove(on_depsgraph_update)
    if _on_load_pre in bpy.app.handlers.load_pre:
        bpy.app.handlers.load_pre.remove(_on_load_pre)

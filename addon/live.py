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
- keeps what a shade built and relights it when only the lighting changed
  (:mod:`addon.relight`); the kept record is freed when live update turns
  off, when another object becomes active, on file load and on undo or redo
  (after which the next live shade rebuilds);
- backs off: when three of the last five relights were slower than their
  budget (:func:`budget`), live update turns off, with the budget and what
  to lower in ``last_error``. A rebuild (the first shade after a change of the mesh,
  the UV map, the resolution, the mode ...) may be slow and does not count;
  a shade that can never be relit (Auto, whose choice per face depends on
  the lights) counts as a relight, since every change costs one.
"""

from __future__ import annotations

import time

import bpy
from bpy.app.handlers import persistent

from ..lib_shading.lighting import ShadingError

#: Seconds to wait after the last change before re-shading.
DEBOUNCE = 0.1
#: Seconds a relight may take (the goals that benchmarks/bench_live.py
#: measures): vertex colours; a texture up to 1024^2, and up to 2048^2; a
#: render up to 1280 x 720 samples. Larger textures and renders get the
#: last two scaled by their samples, up to MAX_BUDGET.
BUDGETS = {"VERTEX_COLORS": 0.05, "TEXTURE_1K": 0.10, "TEXTURE_2K": 0.30, "RENDER": 0.15}
MAX_BUDGET = 0.5
#: Live update turns off when OVER_BUDGET_OF of the last BUDGET_WINDOW
#: relights were over budget, that is when their median is (a relight or
#: two slowed by the machine being busy for a moment do not).
BUDGET_WINDOW = 5
OVER_BUDGET_OF = 3


class _State:
    pending_scene = None   # name of the scene waiting for a re-shade
    due = 0.0              # time.monotonic() at which it may run
    running = False        # a shade is under way (re-entrancy guard)
    ignore = frozenset()   # ID names whose next update is our own write
    last_result = None     # the last live ShadeResult (for tests and the UI)
    last_kind = None       # "relight", "rebuild" or "full" (for tests and the benchmark)
    recent = ()            # seconds of the last BUDGET_WINDOW relights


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


def free() -> None:
    """Free what live update keeps for relighting."""
    from . import relight

    relight.free()
    state.recent = ()


def on_setting_changed(context):
    """Property update callback: schedule a re-shade if live update is on
    (and free the kept buffers when it is off)."""
    scene = None
    try:
        scene = getattr(context, "scene", None)
        if scene is None or state.running:
            return
        if not scene.shading_lab.live_update:
            free()
            return
        schedule(scene)
    except Exception as err:
        if scene is not None:
            _record_error(scene, f"live update: {type(err).__name__}: {err}")


def _relevant(scene, depsgraph, ignore) -> bool:
    """Whether this depsgraph update should re-shade the active object (frees
    the kept buffers when another object has become active)."""
    from . import relight

    view_layer = depsgraph.view_layer
    active = view_layer.objects.active if view_layer is not None else None
    kept = relight.kept_object()
    if kept is not None and (active is None or active.name != kept):
        free()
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


def budget(params, scene) -> tuple[float, str]:
    """``(seconds, what to lower)``: the budget of a relight with ``params``
    (see :data:`BUDGETS`) and the advice that goes with it."""
    if params.target == "VERTEX_COLORS":
        return BUDGETS["VERTEX_COLORS"], "use a lighter mesh (fewer faces, a lower subdivision level)"
    if params.target == "TEXTURE":
        n = int(params.resolution)
        seconds = BUDGETS["TEXTURE_1K"] if n <= 1024 else BUDGETS["TEXTURE_2K"] * max(1.0, (n / 2048) ** 2)
        return min(seconds, MAX_BUDGET), f"lower the texture resolution (now {n})"
    r = scene.render
    samples = (r.resolution_x * r.resolution_y * (r.resolution_percentage / 100) ** 2
               * int(params.supersample) ** 2)
    seconds = BUDGETS["RENDER"] * max(1.0, samples / (1280 * 720))
    return min(seconds, MAX_BUDGET), "lower the render resolution or its percentage, or the supersampling"


def _back_off(scene, settings, params, obj, kind: str, elapsed: float) -> None:
    """Record whether a relight was over budget; turn live update off when
    OVER_BUDGET_OF of the last BUDGET_WINDOW were."""
    if kind == "rebuild":
        return                              # the first shade after a rebuild may be slow
    seconds, lower = budget(params, scene)
    state.recent = (state.recent + (elapsed,))[-BUDGET_WINDOW:]
    over = [t for t in state.recent if t > seconds]
    if len(over) < OVER_BUDGET_OF:
        return
    what = "relights" if kind == "relight" else "re-shades"
    why = ""
    if kind == "full":
        why = " (Auto chooses per face anew with every change and cannot relight: choose Flat, Gouraud or Phong)"
    n, median = len(state.recent), sorted(state.recent)[len(state.recent) // 2]
    settings.live_update = False            # (the update callback is ignored while a shade runs: free here)
    free()
    settings.last_error = (
        f"Live update turned off: {len(over)} of the last {n} {what} of '{obj.name}' "
        f"({params.target.replace('_', ' ').lower()}) took longer than the {seconds:.2f} s budget "
        f"(median {median:.2f} s){why}. To stay live, {lower}; then turn Live Update on again."
    )


def reshade_now(scene):
    """Re-shade ``scene``'s active object with its settings, as live update
    does: a relight of the kept buffers when only the lighting changed, else
    a rebuild (:func:`relight.live_shade`). Returns the :class:`ShadeResult`,
    or None on an error (kept in ``last_error``). Never raises; not
    re-entrant."""
    from . import relight, shade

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
            result, kind = relight.live_shade(context, obj, params)
            elapsed = time.perf_counter() - t0
        state.last_result, state.last_kind = result, kind
        _back_off(scene, settings, params, obj, kind, elapsed)
        return result
    except ShadingError as err:
        free()
        settings.last_error = f"Live update: {err}"
    except Exception as err:
        free()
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
    free()
    state.ignore = frozenset()
    state.running = False


@persistent
def _on_undo_redo(scene, *_args):
    """``undo_post`` / ``redo_post``: what was kept may describe another
    state of the file: free it, and re-shade if live update is on, so that
    the shown result follows the restored settings (an image's pixels are
    not part of an undo step unless it is packed)."""
    try:
        free()
        state.ignore = frozenset()
        scene = bpy.context.scene
        if scene is not None and not state.running and scene.shading_lab.live_update:
            schedule(scene)
    except Exception:  # never raise from a handler
        pass


_HANDLERS = (("depsgraph_update_post", on_depsgraph_update), ("load_pre", _on_load_pre),
             ("load_post", _on_load_pre), ("undo_post", _on_undo_redo), ("redo_post", _on_undo_redo))


def register():
    for name, fn in _HANDLERS:
        handlers = getattr(bpy.app.handlers, name)
        if fn not in handlers:
            handlers.append(fn)


def unregister():
    cancel()
    free()
    for name, fn in _HANDLERS:
        handlers = getattr(bpy.app.handlers, name)
        if fn in handlers:
            handlers.remove(fn)

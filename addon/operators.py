"""Operators. Thin: ``execute`` collects the parameters and hands off to
:func:`.shade.shade_object` (the Shade button), or to
:func:`.compare.engine_render` (a reference render with Eevee or Cycles)."""

import bpy
from bpy.props import StringProperty

from ..lib_shading.lighting import ShadingError
from . import availability, compare, image_store, live, packing, progress, shade
from .properties import shade_properties


def params_from(context, op=None):
    """Scene settings, with any operator property the caller set explicitly
    taking precedence."""
    params = context.scene.shading_lab.to_params()
    if op is not None:
        overrides = {}
        for name in shade_properties():
            if op.properties.is_property_set(name):
                value = getattr(op, name)
                overrides[name] = tuple(value) if hasattr(value, "__len__") and not isinstance(value, str) else value
        params = params.with_overrides(**overrides)
    return params


class SHADINGLAB_OT_shade(bpy.types.Operator):
    """Shade the active mesh (or the named object) with the Shading Lab model"""

    bl_idname = "shading_lab.shade"
    bl_label = "Shade"
    bl_options = {"REGISTER", "UNDO"}

    object_name: StringProperty(name="Object", description="Object to shade (empty: the active object)")

    @classmethod
    def poll(cls, context):
        # From the sidebar the scene settings are checked too (see availability.shade_problem).
        problem = availability.shade_problem(context)
        if problem:
            cls.poll_message_set(problem)
            return False
        return True

    def execute(self, context):
        try:
            params = params_from(context, self)
            obj = shade.pick_object(context.scene, context.view_layer, self.object_name or None)
            with progress.Progress(context.window_manager, heavy=progress.looks_heavy(obj, params)) as prog:
                result = shade.shade_object(context, obj, params, progress=prog)
        except ShadingError as err:
            return self.failed(context, err)
        return self.finished(context, obj, params, result)

    def invoke(self, context, event):
        """From the UI: a texture or render runs its bake in a worker thread
        while this operator stays modal, showing the progress; Esc cancels
        (nothing is changed then). Vertex colours, and background mode, run
        at once (``execute``)."""
        try:
            params = params_from(context, self)
            if params.target not in ("TEXTURE", "RENDER") or bpy.app.background or context.window is None:
                return self.execute(context)
            obj = shade.pick_object(context.scene, context.view_layer, self.object_name or None)
            self._job = shade.ShadeJob(context, obj, params)
        except ShadingError as err:
            return self.failed(context, err)
        self._obj_name, self._params = obj.name, params
        if self._job.done:
            return self.finished(context, obj, params, self._job.result)
        live.hold(True)
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.progress_begin(0, 1000)
        wm.modal_handler_add(self)
        if context.workspace is not None:
            context.workspace.status_text_set("Shading Lab: shading... (Esc to cancel)")
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type == "ESC" and event.value == "PRESS":
            self._job.cancel()
        if event.type != "TIMER":
            return {"RUNNING_MODAL"}      # the data is being shaded: nothing else runs meanwhile
        context.window_manager.progress_update(int(self._job.fraction * 1000))
        try:
            done = self._job.poll()
        except ShadingError as err:
            self.end_modal(context)
            return self.failed(context, err)
        except Exception as err:  # a bug: still leave the UI as it was, and say what happened
            self.end_modal(context)
            return self.failed(context, f"{type(err).__name__}: {err}")
        if not done:
            return {"RUNNING_MODAL"}
        self.end_modal(context)
        return self.finished(context, bpy.data.objects.get(self._obj_name), self._params, self._job.result)

    def end_modal(self, context):
        wm = context.window_manager
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        if context.workspace is not None:
            context.workspace.status_text_set(None)
        live.hold(False)

    def failed(self, context, err):
        context.scene.shading_lab.last_error = str(err)
        self.report({"ERROR"}, str(err))
        return {"CANCELLED"}

    def finished(self, context, obj, params, result):
        if params.target in ("TEXTURE", "RENDER"):
            # Before the undo step is pushed, so that undo and redo keep the pixels.
            packing.keep_pixels(bpy.data.images[result.output])
        for warning in result.warnings:
            self.report({"WARNING"}, warning)
        if obj is not None:
            self.show_after(context, obj, params)
        self.report({"INFO"}, f"Shaded '{result.object}' ({result.mode.title()}, {result.triangles} triangles) "
                              f"in {result.seconds['total']:.3f} s")
        return {"FINISHED"}

    def show_after(self, context, obj, params):
        """Show the result in the 3D views if the user asked for it (the
        panel's "Show After Shade"); not in background mode, where there is
        no view to look at."""
        settings = context.scene.shading_lab
        if bpy.app.background or not settings.show_after_shade or params.target == "RENDER":
            return
        from . import viewport

        try:
            viewport.show_result(context, obj, settings.show_mode, params)
        except ShadingError as err:
            self.report({"WARNING"}, f"shaded, but cannot show the result: {err}")


SHADINGLAB_OT_shade.__annotations__.update(shade_properties())

class SHADINGLAB_OT_reference_render(availability.NeedsSceneCamera, bpy.types.Operator):
    """Render the camera view with Eevee or Cycles using the reference material of the
    Shading Lab settings, then restore the scene's materials"""

    bl_idname = "shading_lab.reference_render"
    bl_label = "Reference Render"
    bl_options = {"REGISTER"}

    kind: bpy.props.EnumProperty(name="Reference", items=(
        ("FORMULA", "Formula", "Emission node material evaluating the lecture's model per pixel"),
        ("PHYSICAL", "Physical", "Diffuse BSDF of colour Kd*Cd, lights at radius 0, direct light only"),
    ))

    def execute(self, context):
        params = context.scene.shading_lab.to_params()
        try:
            name = "ShadingLab Reference"
            rgba, seconds = compare.engine_render(context, params, context.scene.render.engine, self.kind)
            img = image_store.store_image(name, rgba, params.overwrite)
            image_store.show_in_image_editor(context, img)
        except ShadingError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        self.report({"INFO"}, f"Reference rendered in {seconds:.2f} s into '{name}'")
        return {"FINISHED"}


classes = (SHADINGLAB_OT_shade, SHADINGLAB_OT_reference_render)
register, unregister = bpy.utils.register_classes_factory(classes)

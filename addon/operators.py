"""Operators. Thin: ``execute`` collects the parameters and hands off to
:func:`.shade.shade_object`."""

import bpy
from bpy.props import StringProperty

from ..lib_shading.lighting import ShadingError
from . import availability, packing, progress, shade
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
            context.scene.shading_lab.last_error = str(err)
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        if params.target in ("TEXTURE", "RENDER"):
            # Before the undo step is pushed, so that undo and redo keep the pixels.
            packing.keep_pixels(bpy.data.images[result.output])
        for warning in result.warnings:
            self.report({"WARNING"}, warning)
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

classes = (SHADINGLAB_OT_shade,)
register, unregister = bpy.utils.register_classes_factory(classes)

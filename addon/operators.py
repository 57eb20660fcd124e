"""Operators. Thin: ``execute`` collects the parameters and hands off to
:func:`.shade.shade_object`."""

import bpy
from bpy.props import StringProperty

from ..lib_shading.lighting import ShadingError
from . import shade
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
        obj = context.active_object
        if obj is None or obj.type != "MESH":
            cls.poll_message_set("Select a mesh object to shade")
            return False
        if obj.mode == "EDIT":
            cls.poll_message_set("Switch to Object Mode (Tab) to shade")
            return False
        return True

    def execute(self, context):
        try:
            params = params_from(context, self)
            obj = shade.pick_object(context.scene, context.view_layer, self.object_name or None)
            result = shade.shade_object(context, obj, params)
        except ShadingError as err:
            context.scene.shading_lab.last_error = str(err)
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        for warning in result.warnings:
            self.report({"WARNING"}, warning)
        self.report({"INFO"}, f"Shaded '{result.object}' ({result.mode.title()}, {result.triangles} triangles) "
                              f"in {result.seconds['total']:.3f} s")
        return {"FINISHED"}


SHADINGLAB_OT_shade.__annotations__.update(shade_properties())

classes = (SHADINGLAB_OT_shade,)
register, unregister = bpy.utils.register_classes_factory(classes)

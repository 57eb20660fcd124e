"""The 3D View sidebar panel."""

import bpy


class SHADINGLAB_PT_main(bpy.types.Panel):
    bl_label = "Shading Lab"
    bl_idname = "SHADINGLAB_PT_main"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Shading Lab"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.shading_lab
        layout.prop(settings, "mode", expand=True)
        col = layout.column()
        for name in ("ka", "kd", "ks", "shininess", "base_color", "specular_color", "ambient_color"):
            col.prop(settings, name)
        layout.prop(settings, "target")
        layout.operator("shading_lab.shade")


classes = (SHADINGLAB_PT_main,)
register, unregister = bpy.utils.register_classes_factory(classes)

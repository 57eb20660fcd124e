# Shading Lab preset: Rubber. Dark, soft and dull.
import bpy
settings = bpy.context.scene.shading_lab

settings.ka = 0.05
settings.kd = 0.5
settings.ks = 0.1
settings.shininess = 4.0
settings.base_color = (0.08, 0.08, 0.08)
settings.specular_color = (1.0, 1.0, 1.0)
settings.ambient_color = (1.0, 1.0, 1.0)
settings.specular_model = 'PHONG'

# Shading Lab preset: Chalk. Pure Lambert: no highlight at all.
import bpy
settings = bpy.context.scene.shading_lab

settings.ka = 0.15
settings.kd = 0.9
settings.ks = 0.0
settings.shininess = 1.0
settings.base_color = (0.9, 0.9, 0.86)
settings.specular_color = (1.0, 1.0, 1.0)
settings.ambient_color = (1.0, 1.0, 1.0)
settings.specular_model = 'PHONG'

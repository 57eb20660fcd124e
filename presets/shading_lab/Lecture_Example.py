# Shading Lab preset: Lecture Example. The lecture's model as printed: a white surface, cos^2 highlight (n = 2).
import bpy
settings = bpy.context.scene.shading_lab

settings.ka = 0.2
settings.kd = 0.6
settings.ks = 0.4
settings.shininess = 2.0
settings.base_color = (1.0, 1.0, 1.0)
settings.specular_color = (1.0, 1.0, 1.0)
settings.ambient_color = (1.0, 1.0, 1.0)
settings.specular_model = 'PHONG'

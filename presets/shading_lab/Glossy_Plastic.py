# Shading Lab preset: Glossy Plastic. Coloured diffuse, a sharp white highlight.
import bpy
settings = bpy.context.scene.shading_lab

settings.ka = 0.1
settings.kd = 0.6
settings.ks = 0.6
settings.shininess = 100.0
settings.base_color = (0.8, 0.08, 0.05)
settings.specular_color = (1.0, 1.0, 1.0)
settings.ambient_color = (1.0, 1.0, 1.0)
settings.specular_model = 'PHONG'

# Shading Lab preset: Matte Plastic. Mostly diffuse, a weak broad highlight.
import bpy
settings = bpy.context.scene.shading_lab

settings.ka = 0.1
settings.kd = 0.75
settings.ks = 0.15
settings.shininess = 10.0
settings.base_color = (0.15, 0.35, 0.8)
settings.specular_color = (1.0, 1.0, 1.0)
settings.ambient_color = (1.0, 1.0, 1.0)
settings.specular_model = 'PHONG'

# Shading Lab preset: Polished Metal. Little diffuse, a tight highlight tinted by the metal (Blinn-Phong).
import bpy
settings = bpy.context.scene.shading_lab

settings.ka = 0.05
settings.kd = 0.25
settings.ks = 0.9
settings.shininess = 800.0
settings.base_color = (0.91, 0.78, 0.42)
settings.specular_color = (0.98, 0.9, 0.6)
settings.ambient_color = (1.0, 1.0, 1.0)
settings.specular_model = 'BLINN'

"""Scene pieces shared by the benchmarks (bpy)."""

import bpy


def add_point_light_and_camera(scene, light_location, camera_location, camera_rotation):
    """A point light of radius 0 and a perspective camera (made the scene's
    camera); returns ``(light, camera)`` objects."""
    light = bpy.data.objects.new("Point", bpy.data.lights.new("Point", "POINT"))
    scene.collection.objects.link(light)
    light.location = light_location
    light.data.shadow_soft_size = 0.0
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    cam.location = camera_location
    cam.rotation_euler = camera_rotation
    scene.camera = cam
    return light, cam

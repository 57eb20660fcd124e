"""Scene builders for the Blender tests and the demo (bpy, no add-on code)."""

import math

import bpy


def add_uv_sphere(name="Sphere", segments=32, rings=16, location=(0, 0, 0), smooth=True):
    bpy.ops.mesh.primitive_uv_sphere_add(segments=segments, ring_count=rings, location=location)
    obj = bpy.context.active_object
    obj.name = name
    if smooth:
        for poly in obj.data.polygons:
            poly.use_smooth = True
    return obj


def add_cube(name="Cube", size=2.0, location=(0, 0, 0)):
    bpy.ops.mesh.primitive_cube_add(size=size, location=location)
    obj = bpy.context.active_object
    obj.name = name
    return obj


def add_light(kind="POINT", name=None, location=(0, 0, 0), rotation=(0, 0, 0), intensity=1.0,
              color=(1, 1, 1), energy=None):
    data = bpy.data.lights.new(name or kind.title(), kind)
    data.color = color
    if energy is not None:
        data.energy = energy
    obj = bpy.data.objects.new(name or kind.title(), data)
    bpy.context.scene.collection.objects.link(obj)
    obj.location = location
    obj.rotation_euler = rotation
    data.shading_lab.intensity = intensity
    return obj


def add_camera(location=(0, -6, 2), look_at=(0, 0, 0), ortho=False, name="Camera"):
    data = bpy.data.cameras.new(name)
    if ortho:
        data.type = "ORTHO"
    obj = bpy.data.objects.new(name, data)
    bpy.context.scene.collection.objects.link(obj)
    obj.location = location
    direction = [look_at[i] - location[i] for i in range(3)]
    from mathutils import Vector

    obj.rotation_euler = Vector(direction).to_track_quat("-Z", "Y").to_euler()
    bpy.context.scene.camera = obj
    return obj


def empty_node_material(name):
    """A new material with a node tree and no nodes in it (``use_nodes`` is
    needed, and so set, before Blender 5.0)."""
    mat = bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    mat.node_tree.nodes.clear()
    return mat


def sphere_scene(segments=32, rings=16):
    """A UV sphere, a point light, a sun and a camera."""
    sphere = add_uv_sphere(segments=segments, rings=rings)
    add_light("POINT", location=(2.0, -2.5, 3.0), intensity=0.8, color=(1.0, 0.9, 0.8))
    add_light("SUN", rotation=(math.radians(40), math.radians(-30), 0), intensity=0.5, color=(0.7, 0.8, 1.0))
    add_camera()
    bpy.context.view_layer.objects.active = sphere
    return sphere

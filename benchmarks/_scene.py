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


def uv_sphere_mesh(segments, rings, name="Sphere"):
    """A smooth UV sphere of radius 1 with its UV map, as
    ``primitive_uv_sphere_add(segments, ring_count=rings)`` makes it (the same
    vertices, faces and UV layout: triangle fans at the poles, quads between),
    built in bulk from NumPy arrays (``foreach_set``): the operator takes
    tens of minutes at millions of faces. ``2 * segments * (rings - 1)``
    triangles. Returns the new mesh."""
    import numpy as np

    s, r = int(segments), int(rings)
    j = np.arange(s)
    phi = np.pi / 2 - 2 * np.pi * j / s                     # columns, as the operator places them
    theta = np.pi * np.arange(1, r) / r                      # rings 1 .. r-1 from the top pole
    ring = np.stack([np.sin(theta)[:, None] * np.cos(phi), np.sin(theta)[:, None] * np.sin(phi),
                     np.broadcast_to(np.cos(theta)[:, None], (r - 1, s))], -1).reshape(-1, 3)
    co = np.concatenate([[[0.0, 0.0, 1.0]], ring, [[0.0, 0.0, -1.0]]]).astype(np.float32)
    top, bottom = 0, len(co) - 1

    def grid(k, jj):                                         # vertex of ring k (0-based), column jj
        return 1 + k * s + jj % s

    k = np.arange(r - 2)[:, None]
    fan_top = np.stack([grid(0, j), np.full(s, top), grid(0, j + 1)], -1)
    quads = np.stack([grid(k + 1, j), grid(k, j), grid(k, j + 1), grid(k + 1, j + 1)], -1).reshape(-1, 4)
    fan_bottom = np.stack([np.full(s, bottom), grid(r - 2, j), grid(r - 2, j + 1)], -1)

    # u of a face's two columns: a at column j, b = a - 1/s at j + 1; the seam face takes a = 1.
    a_num = (3 * s // 4 - j) % s
    a = np.where(a_num == 0, s, a_num) / s
    b = a - 1.0 / s
    v = 1.0 - np.arange(r + 1) / r                           # v of ring k (0: the top pole)
    uv_top = np.stack([np.stack([a, np.full(s, v[1])], -1), np.stack([(a + b) / 2, np.full(s, 1.0)], -1),
                       np.stack([b, np.full(s, v[1])], -1)], 1)
    vk, vk1 = np.broadcast_to(v[1:r - 1, None], (r - 2, s)), np.broadcast_to(v[2:r, None], (r - 2, s))
    aa, bb = np.broadcast_to(a, (r - 2, s)), np.broadcast_to(b, (r - 2, s))
    uv_quads = np.stack([np.stack([aa, vk1], -1), np.stack([aa, vk], -1), np.stack([bb, vk], -1),
                         np.stack([bb, vk1], -1)], 2).reshape(-1, 4, 2)
    uv_bottom = np.stack([np.stack([(a + b) / 2, np.zeros(s)], -1), np.stack([a, np.full(s, v[r - 1])], -1),
                          np.stack([b, np.full(s, v[r - 1])], -1)], 1)

    corners = np.concatenate([fan_top.ravel(), quads.ravel(), fan_bottom.ravel()]).astype(np.int32)
    uv = np.concatenate([uv_top.reshape(-1, 2), uv_quads.reshape(-1, 2), uv_bottom.reshape(-1, 2)])
    sizes = np.concatenate([np.full(s, 3), np.full(len(quads), 4), np.full(s, 3)]).astype(np.int32)
    starts = np.zeros(len(sizes), np.int32)
    np.cumsum(sizes[:-1], out=starts[1:])

    me = bpy.data.meshes.new(name)
    me.vertices.add(len(co))
    me.vertices.foreach_set("co", co.ravel())
    me.loops.add(len(corners))
    me.loops.foreach_set("vertex_index", corners)
    me.polygons.add(len(sizes))
    me.polygons.foreach_set("loop_start", starts)
    me.update(calc_edges=True)
    me.uv_layers.new(name="UVMap").uv.foreach_set("vector", uv.astype(np.float32).ravel())
    me.shade_smooth()
    return me

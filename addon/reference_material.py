"""Reference materials: the lecture's model (spec 1) as a node material that
Eevee and Cycles evaluate per pixel, and a PHYSICAL Diffuse BSDF reference.

FORMULA (the "GPU reference" of the very same formulas), an Emission shader
of strength 1 whose colour is spec 1 built from:

- ``N``: the Geometry node's Normal (Blender's shading normal, flipped on
  back faces by both engines); for FLAT, the face normal stored as a face
  attribute on a temporary flat-shaded copy of the evaluated mesh, flipped
  where the Geometry node says Backfacing;
- ``P``: the Geometry node's Position; for FLAT, the face centre (mean of
  its vertices, as ``MeshPolygon.center``) from a face attribute;
- ``V``: the Geometry node's Incoming (towards the camera for camera rays;
  the camera's +Z for an orthographic camera), as spec 3; for FLAT with a
  perspective camera, towards the camera from the face centre (spec 5: the
  whole model is evaluated at the centre), from a Combine XYZ driven by the
  camera;
- light positions and directions: Combine XYZ nodes driven by the light
  objects (world location, world +Z axis), so moving a light updates the
  reference; colours (Il, with the chosen units) are set when it is built.

Mirrors (spec 11): where the material has Kr > 0 and the Reflection Depth
is above 0, the Emission is added to a Glossy BSDF of colour Kr and
roughness 0 (GGX), which Cycles renders as a perfect mirror with no Fresnel
term in Blender 4.5 and 5.3 (blender_tests/test_reflections.py measures it:
the reflected world is Kr times its colour at every angle). The emission of
what the mirror ray meets is evaluated with the Geometry node's Incoming,
the reversed ray, as spec 11 asks. The lights are hidden from glossy rays
(the model's lights are points, not objects a mirror shows), and the
comparison sets Cycles' glossy bounces to the Reflection Depth minus one
(Cycles counts the emission or World that the last mirror ray meets as
direct light).

PHYSICAL: a Diffuse BSDF of colour Kd*Cd; the lights are set to radius 0
(sun angle 0), the world is removed, and the engine is asked for direct
light only.

Everything changed is recorded and put back by :meth:`ReferenceSetup.restore`
(material slots, meshes, modifiers' render visibility, light radii, the
world). The materials and temporary meshes it makes are marked as Shading
Lab's own and removed afterwards.
"""

from __future__ import annotations

import math

import numpy as np

import bpy

from ..lib_shading.lighting import ShadingError
from . import blender_io, materials

KINDS = ("FORMULA", "PHYSICAL")
CENTER_ATTR = "shading_lab_center"
NORMAL_ATTR = "shading_lab_face_normal"
MATERIAL_NAME = "ShadingLab Reference"


class _Nodes:
    """A small helper to build shader node graphs."""

    def __init__(self, tree):
        self.tree = tree
        self.nodes, self.links = tree.nodes, tree.links
        self.x = 0

    def node(self, kind, **props):
        n = self.nodes.new(kind)
        n.location = (self.x, 0)
        self.x += 20
        for k, v in props.items():
            setattr(n, k, v)
        return n

    def _in(self, socket, value):
        if hasattr(value, "is_output") or isinstance(value, bpy.types.NodeSocket):
            self.links.new(value, socket)
        elif value is not None:
            socket.default_value = value

    def math(self, op, a, b=None, clamp=False):
        n = self.node("ShaderNodeMath", operation=op, use_clamp=clamp)
        self._in(n.inputs[0], a)
        if b is not None:
            self._in(n.inputs[1], b)
        return n.outputs[0]

    def vmath(self, op, a, b=None, scale=None):
        n = self.node("ShaderNodeVectorMath", operation=op)
        self._in(n.inputs[0], a)
        if b is not None:
            self._in(n.inputs[1], b)
        if scale is not None:
            self._in(n.inputs["Scale"], scale)
        out = "Value" if op in ("DOT_PRODUCT", "LENGTH", "DISTANCE") else "Vector"
        return n.outputs[out]

    def vec(self, values):
        n = self.node("ShaderNodeCombineXYZ")
        for i in range(3):
            n.inputs[i].default_value = float(values[i])
        return n

    def driven_vec(self, obj, kind):
        """A Combine XYZ driven by ``obj``: ``LOC`` its world location, ``ZAXIS`` its world +Z axis."""
        n = self.node("ShaderNodeCombineXYZ")
        m = obj.matrix_world
        for i in range(3):
            sock = n.inputs[i]
            sock.default_value = m[i][3] if kind == "LOC" else m[i][2]
            drv = sock.driver_add("default_value").driver
            var = drv.variables.new()
            var.name = "v"
            if kind == "LOC":
                drv.type = "AVERAGE"
                var.type = "TRANSFORMS"
                var.targets[0].id = obj
                var.targets[0].transform_type = "LOC_" + "XYZ"[i]
                var.targets[0].transform_space = "WORLD_SPACE"
            else:
                drv.type = "SCRIPTED"
                drv.expression = "v"
                var.type = "SINGLE_PROP"
                var.targets[0].id_type = "OBJECT"
                var.targets[0].id = obj
                # RNA indexes the matrix column first: [2][i] is row i of column 2.
                var.targets[0].data_path = f"matrix_world[2][{i}]"
        return n.outputs[0]


def _cd_socket(b: _Nodes, m, source):
    """Cd as a socket: the constant ``m.base_color``, or (``source = (kind,
    detail)``, see ``materials.reference_source``) the same image (its
    node's image, extension and UV map, Linear interpolation) or the colour
    attribute that the shade samples."""
    kind, detail = source if source is not None else (None, None)
    if kind == "IMAGE":
        tex = b.node("ShaderNodeTexImage", image=detail.image, extension=detail.extension, interpolation="Linear")
        uv_name = materials.node_uv_map(detail, [], detail.id_data)
        if uv_name:
            uv = b.node("ShaderNodeUVMap", uv_map=uv_name)
            b.links.new(uv.outputs["UV"], tex.inputs["Vector"])
        return tex.outputs["Color"]
    if kind == "ATTRIBUTE":
        attr = b.node("ShaderNodeVertexColor", layer_name=detail)
        return attr.outputs["Color"]
    return b.vec(np.array(m.base_color)).outputs[0]


def _formula_tree(mat, params, lights, light_objs, flat: bool, camera=None, material=None, source=None):
    """Build spec 1 into ``mat``'s node tree (Emission). ``camera``: the scene camera object (FLAT's V).
    ``material``: the coefficients (default the scene's), ``source``: a varying Cd (:func:`_cd_socket`)."""
    tree = mat.node_tree
    tree.nodes.clear()
    b = _Nodes(tree)
    geo = b.node("ShaderNodeNewGeometry")
    V = geo.outputs["Incoming"]
    if flat:
        ac = b.node("ShaderNodeAttribute", attribute_type="GEOMETRY", attribute_name=CENTER_ATTR)
        tp = b.node("ShaderNodeVectorTransform", vector_type="POINT", convert_from="OBJECT", convert_to="WORLD")
        b.links.new(ac.outputs["Vector"], tp.inputs["Vector"])
        P = tp.outputs["Vector"]
        an = b.node("ShaderNodeAttribute", attribute_type="GEOMETRY", attribute_name=NORMAL_ATTR)
        tn = b.node("ShaderNodeVectorTransform", vector_type="NORMAL", convert_from="OBJECT", convert_to="WORLD")
        b.links.new(an.outputs["Vector"], tn.inputs["Vector"])
        sign = b.math("SUBTRACT", 1.0, b.math("MULTIPLY", geo.outputs["Backfacing"], 2.0))
        N = b.vmath("SCALE", b.vmath("NORMALIZE", tn.outputs["Vector"]), scale=sign)
        if camera is not None and camera.data.type != "ORTHO":
            V = b.vmath("NORMALIZE", b.vmath("SUBTRACT", b.driven_vec(camera, "LOC"), P))
    else:
        P = geo.outputs["Position"]
        N = geo.outputs["Normal"]
    m = (material or params.material()).validate()
    cd, cs, ia = np.array(m.base_color), np.array(m.specular_color), np.array(m.ambient_color)
    cd_node = None if source is None else _cd_socket(b, m, source)
    if cd_node is None:
        total = b.vec(ia * m.ka * cd).outputs[0]
    else:
        total = b.vmath("MULTIPLY", b.vec(ia * m.ka).outputs[0], cd_node)
    ndv_ok = b.math("GREATER_THAN", b.vmath("DOT_PRODUCT", N, V), 0.0)
    inverse_square = params.attenuation == "INVERSE_SQUARE" or params.units == "PHYSICAL"
    for light, obj in zip(lights, light_objs):
        if not np.any(light.color != 0):
            continue
        att = None
        if light.kind == "SUN":
            L = b.driven_vec(obj, "ZAXIS")
            L = b.vmath("NORMALIZE", L)
        else:
            d = b.vmath("SUBTRACT", b.driven_vec(obj, "LOC"), P)
            L = b.vmath("NORMALIZE", d)
            if inverse_square:
                dist2 = b.vmath("DOT_PRODUCT", d, d)
                att = b.math("DIVIDE", 1.0, b.math("MAXIMUM", dist2, 1e-30))
            if light.kind == "SPOT":
                axis = b.vmath("SCALE", b.vmath("NORMALIZE", b.driven_vec(obj, "ZAXIS")), scale=-1.0)
                cos_a = b.math("MULTIPLY", b.vmath("DOT_PRODUCT", L, axis), -1.0)
                cos_half = math.cos(min(max(light.spot_size, 0.0), math.pi) / 2.0)
                mask = b.math("GREATER_THAN", cos_a, cos_half)
                spread = (1.0 - cos_half) * max(min(light.spot_blend, 1.0), 0.0)
                if spread > 0:
                    t = b.math("DIVIDE", b.math("SUBTRACT", cos_a, cos_half), spread, clamp=True)
                    smooth = b.math("MULTIPLY", b.math("MULTIPLY", t, t), b.math("SUBTRACT", 3.0, b.math("MULTIPLY", t, 2.0)))
                    mask = b.math("MULTIPLY", mask, smooth)
                att = mask if att is None else b.math("MULTIPLY", att, mask)
        ndl = b.vmath("DOT_PRODUCT", N, L)
        lit = b.math("GREATER_THAN", ndl, 0.0)
        diffuse = b.math("MULTIPLY", b.math("MAXIMUM", ndl, 0.0), m.kd)
        spec = None
        if m.ks > 0:
            if m.specular_model == "BLINN":
                x = b.vmath("DOT_PRODUCT", N, b.vmath("NORMALIZE", b.vmath("ADD", L, V)))
            else:
                R = b.vmath("SUBTRACT", b.vmath("SCALE", N, scale=b.math("MULTIPLY", ndl, 2.0)), L)
                x = b.vmath("DOT_PRODUCT", R, V)
            ok = b.math("MULTIPLY", b.math("MULTIPLY", b.math("GREATER_THAN", x, 0.0), lit), ndv_ok)
            base = b.math("MINIMUM", b.math("MAXIMUM", x, 1e-30), 1.0)
            spec = b.math("MULTIPLY", b.math("MULTIPLY", b.math("POWER", base, float(m.shininess)), ok), m.ks)
        if att is not None:
            diffuse = b.math("MULTIPLY", diffuse, att)
            if spec is not None:
                spec = b.math("MULTIPLY", spec, att)
        term = b.vmath("SCALE", b.vec(cd).outputs[0] if cd_node is None else cd_node, scale=diffuse)
        if spec is not None:
            term = b.vmath("ADD", term, b.vmath("SCALE", b.vec(cs).outputs[0], scale=spec))
        term = b.vmath("MULTIPLY", term, b.vec(light.color).outputs[0])
        total = b.vmath("ADD", total, term)
    em = b.node("ShaderNodeEmission")
    b.links.new(total, em.inputs["Color"])
    em.inputs["Strength"].default_value = 1.0
    surface = em.outputs[0]
    if m.kr > 0 and int(getattr(params, "reflection_depth", 0)) > 0:
        glossy = b.node("ShaderNodeBsdfGlossy", distribution="GGX")
        glossy.inputs["Color"].default_value = (m.kr, m.kr, m.kr, 1.0)
        glossy.inputs["Roughness"].default_value = 0.0
        add = b.node("ShaderNodeAddShader")
        b.links.new(surface, add.inputs[0])
        b.links.new(glossy.outputs[0], add.inputs[1])
        surface = add.outputs[0]
    out = b.node("ShaderNodeOutputMaterial", target="ALL")
    b.links.new(surface, out.inputs["Surface"])


def _physical_tree(mat, params, material=None, source=None):
    tree = mat.node_tree
    tree.nodes.clear()
    b = _Nodes(tree)
    m = (material or params.material()).validate()
    bsdf = b.node("ShaderNodeBsdfDiffuse")
    if source is None:
        col = np.array(m.base_color) * m.kd
        bsdf.inputs["Color"].default_value = (*col, 1.0)
    else:
        b.links.new(b.vmath("SCALE", _cd_socket(b, m, source), scale=m.kd), bsdf.inputs["Color"])
    bsdf.inputs["Roughness"].default_value = 0.0
    out = b.node("ShaderNodeOutputMaterial", target="ALL")
    b.links.new(bsdf.outputs[0], out.inputs["Surface"])


def light_objects(scene, depsgraph, which="VISIBLE"):
    """The light objects matching ``blender_io.scene_lights`` order."""
    view_layer = depsgraph.view_layer
    out = []
    for obj in scene.objects:
        if obj.type != "LIGHT" or not obj.visible_get(view_layer=view_layer):
            continue
        settings = getattr(obj.data, "shading_lab", None)
        if which == "PICKED" and settings is not None and not settings.use:
            continue
        out.append(obj)
    return out


class ReferenceSetup:
    """Put the reference material on every visible mesh; undo it with :meth:`restore`.

    ``with ReferenceSetup(context, params, "FORMULA"): bpy.ops.render.render()``
    """

    def __init__(self, context, params, kind="FORMULA"):
        kind = kind.upper()
        if kind not in KINDS:
            raise ShadingError(f"reference kind must be FORMULA or PHYSICAL, got {kind!r}")
        self.context, self.params, self.kind = context, params.validate(), kind
        self._undo = []        # callables run in reverse order
        self._built = False

    def __enter__(self):
        self.build()
        return self

    def __exit__(self, *exc):
        self.restore()
        return False

    def _set(self, owner, attr, value):
        old = getattr(owner, attr)
        self._undo.append(lambda: setattr(owner, attr, old))
        setattr(owner, attr, value)

    def build(self):
        from .render import visible_meshes

        context, params = self.context, self.params
        scene = context.scene
        depsgraph = context.evaluated_depsgraph_get()
        lights = blender_io.scene_lights(scene, depsgraph, params.units, params.lights)
        lobjs = light_objects(scene, depsgraph, params.lights)
        if params.ks > 0 and scene.camera is None:
            raise ShadingError("Ks > 0 needs a viewer: add a camera to the scene (or set Ks to 0)")
        flat = params.mode == "FLAT" and self.kind == "FORMULA"
        self.flat, self.lights, self.light_objs = flat, lights, lobjs
        self._references = {}
        self.warnings = []
        self._pixels = {}
        mat = self.material = self._reference(None)
        if self.kind != "FORMULA":
            for obj in lobjs:
                if obj.data.type in ("POINT", "SPOT"):
                    self._set(obj.data, "shadow_soft_size", 0.0)
                elif obj.data.type == "SUN":
                    self._set(obj.data, "angle", 0.0)
            self._set(scene, "world", None)
        else:
            for obj in lobjs:                                   # a mirror shows no lamp (spec 11)
                self._set(obj, "visible_glossy", False)
        for obj in visible_meshes(scene, context.view_layer):
            if flat:
                self._flat_copy(obj, depsgraph)
            self._assign(obj, mat)
        self._built = True
        context.view_layer.update()
        return mat

    def _flat_copy(self, obj, depsgraph):
        """Swap in a flat-shaded copy of the evaluated mesh carrying face centres and normals."""
        me = bpy.data.meshes.new_from_object(obj.evaluated_get(depsgraph))
        me.name = f"ShadingLab Reference {obj.name}"
        me[blender_io.OWNED_KEY] = "mesh"
        n = len(me.polygons)
        centers = np.empty(n * 3, np.float32)
        normals = np.empty(n * 3, np.float32)
        me.polygons.foreach_get("center", centers)
        me.polygons.foreach_get("normal", normals)
        me.polygons.foreach_set("use_smooth", np.zeros(n, bool))
        # Stored per corner (each face's value on each of its corners), which
        # both engines of every supported version interpolate to the constant.
        sizes = np.empty(n, np.int32)
        me.polygons.foreach_get("loop_total", sizes)
        face_of_corner = np.repeat(np.arange(n), sizes)
        for name, data in ((CENTER_ATTR, centers), (NORMAL_ATTR, normals)):
            attr = me.attributes.new(name, "FLOAT_VECTOR", "CORNER")
            attr.data.foreach_set("vector", data.reshape(-1, 3)[face_of_corner].ravel())
        old = obj.data
        obj.data = me
        self._undo.append(lambda: bpy.data.meshes.remove(me))
        self._undo.append(lambda: setattr(obj, "data", old))
        for mod in obj.modifiers:
            self._set(mod, "show_render", False)
            self._set(mod, "show_viewport", False)

    def _reference(self, source_mat):
        """The reference material for a slot holding ``source_mat`` (None:
        the scene's settings), made once per material (spec 10: each
        material's own values, image node and UV map, or attribute)."""
        own = materials.uses_own_settings(source_mat)
        key = source_mat.name if own else None
        if key in self._references:
            return self._references[key]
        params = self.params
        mat = bpy.data.materials.new(MATERIAL_NAME if key is None else f"{MATERIAL_NAME} {key}")
        mat[blender_io.OWNED_KEY] = "material"
        if mat.node_tree is None:          # Blender 4.5; from 5.0 a material always has its node tree
            mat.use_nodes = True
        self._undo.append(lambda: bpy.data.materials.remove(mat))
        material, source = None, None
        if own:
            material, kind, detail = materials.reference_source(source_mat, params.material(), self.warnings,
                                                                self._pixels)
            source = None if kind is None else (kind, detail)
        if self.kind == "FORMULA":
            _formula_tree(mat, params, self.lights, self.light_objs, self.flat, self.context.scene.camera,
                          material, source)
        else:
            _physical_tree(mat, params, material, source)
        self._references[key] = mat
        return mat

    def _assign(self, obj, mat):
        if len(obj.material_slots) == 0:
            obj.data.materials.append(mat)
            data = obj.data
            self._undo.append(lambda: data.materials.pop(index=len(data.materials) - 1))
            return
        for slot in obj.material_slots:
            if slot.material is not None and slot.material in self._references.values():
                continue                     # a mesh shared with an object already done
            self._set(slot, "material", self._reference(slot.material))

    def restore(self):
        while self._undo:
            fn = self._undo.pop()
            try:
                fn()
            except (ReferenceError, RuntimeError):
                pass
        self._built = False


def register():
    pass


def unregister():
    pass

"""Settings: ``scene.shading_lab``, ``light.shading_lab`` (spec 7) and
``material.shading_lab`` (spec 10)."""

import bpy
from bpy.props import (
    BoolProperty,
    EnumProperty,
    FloatProperty,
    FloatVectorProperty,
    IntProperty,
    PointerProperty,
    StringProperty,
)
from bpy.types import PropertyGroup

from .params import ShadeParams, param_names

_D = ShadeParams()


def _live_update(self, context):
    # Imported lazily: live.py imports this module.
    from . import live

    live.on_setting_changed(context)


MODE_ITEMS = (
    ("FLAT", "Flat", "One colour per face, from the face normal at the face centre"),
    ("GOURAUD", "Gouraud", "Lighting at the corners, colours interpolated across each triangle"),
    ("PHONG", "Phong", "Normals interpolated, lighting evaluated per pixel or texel"),
    ("AUTO", "Auto", "Per face, the cheapest of Flat, Gouraud and Phong whose estimated error is within "
                     "the tolerance (vertex colours: Flat or Gouraud)"),
)
TARGET_ITEMS = (
    ("VERTEX_COLORS", "Vertex Colors", "A FLOAT_COLOR corner attribute on the mesh"),
    ("TEXTURE", "Texture", "A float image baked in UV space"),
    ("RENDER", "Render", "A float image of the camera view"),
)
NORMAL_ITEMS = (
    ("BLENDER", "Blender", "Blender's own corner normals (flat faces, sharp edges, custom normals)"),
    ("MEAN", "Mean", "The lecture's mean of the unit face normals around each vertex"),
    ("AREA", "Area", "Face normals weighted by face area"),
    ("ANGLE", "Angle", "Face normals weighted by the corner angle"),
)
SPECULAR_ITEMS = (
    ("PHONG", "Phong", "(R.V)^n with R the reflected light direction"),
    ("BLINN", "Blinn-Phong", "(N.H)^n with H the half vector"),
)
ATTENUATION_ITEMS = (
    ("NONE", "None", "No fall-off with distance, as in the lecture"),
    ("INVERSE_SQUARE", "Inverse Square", "1/d^2 for point, spot and area lights"),
)
UNITS_ITEMS = (
    ("LECTURE", "Lecture", "Light intensity is the Shading Lab intensity of each light"),
    ("PHYSICAL", "Physical", "Light intensity from Blender's power/strength, to match Cycles (area lights are not matched)"),
)
INTERPOLATION_ITEMS = (
    ("PERSPECTIVE", "Perspective", "Perspective-correct interpolation in camera renders"),
    ("AFFINE", "Affine", "The lecture's screen-space interpolation (shows the warping)"),
)
VISIBILITY_ITEMS = (
    ("RASTER", "Rasterized", "Camera renders find what each sample sees with the rasterizer and its depth buffer"),
    ("RAYS", "Ray cast", "Camera renders cast one ray from the eye through each sample's centre; "
                         "the same surface samples, shading and resolve"),
)
SHADOW_ITEMS = (
    ("OFF", "Off", "No shadows: the lecture's local model (every light reaches every point that faces it)"),
    ("RAY_TRACED", "Ray Traced", "A shadow ray from each shaded point to each light: occluded light adds nothing"),
)
LIGHTS_ITEMS = (
    ("VISIBLE", "All Visible", "Every visible light object"),
    ("PICKED", "Picked", "Only lights whose Shading Lab 'Use' box is ticked"),
)


class SHADINGLAB_PG_light(PropertyGroup):
    intensity: FloatProperty(
        name="Intensity", description="Light intensity Il in lecture units (independent of Blender's Watts)",
        default=1.0, soft_min=0.0, soft_max=10.0, update=_live_update,
    )
    use: BoolProperty(name="Use", description="Use this light when lights are 'Picked'", default=True,
                      update=_live_update)


def shade_properties(update=None) -> dict:
    """The shade settings as ``bpy.props`` definitions, shared by the scene
    property group (with a live-update callback) and the shade operator (as
    overrides). Soft limits only: out-of-range values are rejected at shade
    time with a message, never silently clamped (spec 1)."""
    up = {"update": update} if update else {}
    return {
        "mode": EnumProperty(name="Mode", items=MODE_ITEMS, default=_D.mode, **up),
        "target": EnumProperty(name="Target", items=TARGET_ITEMS, default=_D.target, **up),
        "ka": FloatProperty(name="Ka", description="Ambient coefficient, in [0, 1]", default=_D.ka,
                            soft_min=0.0, soft_max=1.0, **up),
        "kd": FloatProperty(name="Kd", description="Diffuse coefficient, in [0, 1]", default=_D.kd,
                            soft_min=0.0, soft_max=1.0, **up),
        "ks": FloatProperty(name="Ks", description="Specular coefficient, in [0, 1]", default=_D.ks,
                            soft_min=0.0, soft_max=1.0, **up),
        "shininess": FloatProperty(name="Shininess", description="Specular exponent n, in [0, 10000]",
                                   default=_D.shininess, soft_min=0.0, soft_max=512.0, **up),
        "kr": FloatProperty(name="Kr", description="Mirror reflectance, in [0, 1]: the colour becomes local + Kr "
                                                   "times what the mirror ray sees", default=_D.kr,
                            soft_min=0.0, soft_max=1.0, **up),
        "reflection_depth": IntProperty(name="Reflection Depth", default=_D.reflection_depth, soft_min=0,
                                        soft_max=8, description="Mirror bounces traced where Kr > 0 (0 to 8; "
                                                                "0: no reflections)", **up),
        "base_color": FloatVectorProperty(name="Base Color", subtype="COLOR", size=3, default=_D.base_color,
                                          soft_min=0.0, soft_max=1.0, **up),
        "specular_color": FloatVectorProperty(name="Specular Color", subtype="COLOR", size=3,
                                              default=_D.specular_color, soft_min=0.0, soft_max=1.0, **up),
        "ambient_color": FloatVectorProperty(name="Ambient Light", subtype="COLOR", size=3,
                                             default=_D.ambient_color, soft_min=0.0, soft_max=1.0, **up),
        "specular_model": EnumProperty(name="Specular", items=SPECULAR_ITEMS, default=_D.specular_model, **up),
        "normals": EnumProperty(name="Normals", items=NORMAL_ITEMS, default=_D.normals, **up),
        "attenuation": EnumProperty(name="Attenuation", items=ATTENUATION_ITEMS, default=_D.attenuation, **up),
        "units": EnumProperty(name="Units", items=UNITS_ITEMS, default=_D.units, **up),
        "interpolation": EnumProperty(name="Interpolation", items=INTERPOLATION_ITEMS,
                                      default=_D.interpolation, **up),
        "visibility": EnumProperty(name="Visibility", items=VISIBILITY_ITEMS, default=_D.visibility, **up),
        "lights": EnumProperty(name="Lights", items=LIGHTS_ITEMS, default=_D.lights, **up),
        "shadows": EnumProperty(name="Shadows", items=SHADOW_ITEMS, default=_D.shadows, **up),
        "area_samples": IntProperty(name="Area Shadow Samples", default=_D.area_samples, min=1, soft_max=64,
                                    description="Ray-traced shadows: rays per point to an area light, stratified "
                                                "over its shape (the same points everywhere)", **up),
        "resolution": IntProperty(name="Resolution", description="Texture size in texels (square, 1 to 16384)",
                                  default=_D.resolution, soft_min=1, soft_max=8192, **up),
        "supersample": IntProperty(name="Supersample", description="s x s samples per render pixel",
                                   default=_D.supersample, soft_min=1, soft_max=8, **up),
        "margin": IntProperty(name="Margin", description="Texture margin in texels", default=_D.margin,
                              soft_min=0, soft_max=64, **up),
        "attribute_name": StringProperty(name="Attribute", default=_D.attribute_name,
                                         description="Name of the colour attribute to write"),
        "image_name": StringProperty(name="Image", default=_D.image_name,
                                     description="Image name (empty: 'ShadingLab <object>')"),
        "overwrite": BoolProperty(name="Overwrite", default=False,
                                  description="Overwrite an attribute or image of the target name "
                                              "that Shading Lab did not create"),
        "tolerance": FloatProperty(name="Tolerance", default=_D.tolerance, soft_min=0.001, soft_max=0.2,
                                   precision=3, step=0.1,
                                   description="Auto mode: the largest error (per channel, linear) that Auto "
                                               "may leave against Phong on the same mesh; greater than 0", **up),
        "ignore_memory_limit": BoolProperty(
            name="No Memory Limit", default=False,
            description="Shade even when the estimated memory of the shade exceeds the memory available "
                        "(Blender may then run out of memory and be killed, losing unsaved work)"),
    }


BASE_COLOR_FROM_ITEMS = (
    ("SETTING", "Setting", "The Base Color set here"),
    ("MATERIAL", "Material", "The Principled BSDF's Base Color (its value where nothing is linked), "
                             "else the material's viewport display colour"),
    ("IMAGE", "Image", "The image of the Image Texture node linked to the Principled BSDF's Base Color, "
                       "with that node's UV map (else the active render UV map), converted to linear"),
    ("ATTRIBUTE", "Attribute", "A colour attribute of the mesh, by name (linear)"),
)


class SHADINGLAB_PG_material(PropertyGroup):
    """``Material.shading_lab`` (spec 10): with Use Scene Settings on (the
    default) the material's faces shade with the scene's coefficients."""

    use_scene_settings: BoolProperty(
        name="Use Scene Settings", default=True, update=_live_update,
        description="Shade this material's faces with the scene's coefficients and base colour; "
                    "off: with the ones below")
    ka: FloatProperty(name="Ka", description="Ambient coefficient, in [0, 1]", default=_D.ka,
                      soft_min=0.0, soft_max=1.0, update=_live_update)
    kd: FloatProperty(name="Kd", description="Diffuse coefficient, in [0, 1]", default=_D.kd,
                      soft_min=0.0, soft_max=1.0, update=_live_update)
    ks: FloatProperty(name="Ks", description="Specular coefficient, in [0, 1]", default=_D.ks,
                      soft_min=0.0, soft_max=1.0, update=_live_update)
    shininess: FloatProperty(name="Shininess", description="Specular exponent n, in [0, 10000]",
                             default=_D.shininess, soft_min=0.0, soft_max=512.0, update=_live_update)
    kr: FloatProperty(name="Kr", description="Mirror reflectance, in [0, 1]: the colour becomes local + Kr times "
                                                   "what the mirror ray sees",
                      default=0.0, soft_min=0.0, soft_max=1.0, update=_live_update)
    base_color: FloatVectorProperty(name="Base Color", subtype="COLOR", size=3, default=_D.base_color,
                                    soft_min=0.0, soft_max=1.0, update=_live_update)
    specular_color: FloatVectorProperty(name="Specular Color", subtype="COLOR", size=3,
                                        default=_D.specular_color, soft_min=0.0, soft_max=1.0,
                                        update=_live_update)
    base_color_from: EnumProperty(name="Base Color From", items=BASE_COLOR_FROM_ITEMS, default="SETTING",
                                  update=_live_update, description="Where Cd comes from")
    attribute_name: StringProperty(name="Color Attribute", default="Color", update=_live_update,
                                   description="The colour attribute that gives Cd (Base Color From: Attribute)")


class SHADINGLAB_PG_settings(PropertyGroup):
    live_update: BoolProperty(name="Live Update", default=False, update=_live_update,
                              description="Re-shade the active object when a setting, light, "
                                          "object or camera changes")
    show_after_shade: BoolProperty(name="Show After Shade", default=True,
                                   description="After a shade from the panel, show the result in the 3D views "
                                               "(Restore puts them back)")
    show_mode: EnumProperty(name="Show As", default="SOLID", items=(
        ("SOLID", "Solid: Attribute", "Solid view coloured by the result attribute, with flat lighting"),
        ("MATERIAL", "Preview Material", "An add-on material that shows the result as emission (Material Preview)"),
    ))
    # The last run's figures (read-only in the UI).
    last_object: StringProperty(name="Object")
    last_seconds: FloatProperty(name="Seconds")
    last_triangles: IntProperty(name="Triangles")
    last_pixels: IntProperty(name="Pixels")
    last_warnings: StringProperty(name="Warnings")
    last_error: StringProperty(name="Error")
    last_auto: StringProperty(name="Auto", description="What Auto chose in the last run, and why")
    last_rays: StringProperty(name="Shadow Rays", description="Shadow rays of the last run: traced and skipped")

    def to_params(self) -> ShadeParams:
        values = {}
        for name in param_names():
            value = getattr(self, name)
            if hasattr(value, "__len__") and not isinstance(value, str):
                value = tuple(value)
            values[name] = value
        return ShadeParams(**values)


SHADINGLAB_PG_settings.__annotations__.update(shade_properties(_live_update))

classes = (SHADINGLAB_PG_light, SHADINGLAB_PG_material, SHADINGLAB_PG_settings)
_register, _unregister = bpy.utils.register_classes_factory(classes)


def register():
    _register()
    bpy.types.Scene.shading_lab = PointerProperty(type=SHADINGLAB_PG_settings)
    bpy.types.Light.shading_lab = PointerProperty(type=SHADINGLAB_PG_light)
    bpy.types.Material.shading_lab = PointerProperty(type=SHADINGLAB_PG_material)


def unregister():
    del bpy.types.Material.shading_lab
    del bpy.types.Light.shading_lab
    del bpy.types.Scene.shading_lab
    _unregister()

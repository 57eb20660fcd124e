"""The command-line plumbing that ``shade``, ``compare`` and ``bench``
share (spec 8): the parser that reports errors as one line, the shade
options and their help, the shade parameters from the scene and the
options, opening the scene, checking output paths, atomic writes and the
progress printer. It imports no subcommand; ``cli`` imports the subcommands.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile

import bpy

from .params import ShadeParams

_DEFAULTS = ShadeParams()


class CliError(Exception):
    """A user error on the command line (reported as one line, exit 1)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse would exit 2 with a usage block
        raise CliError(message)


def _rgb(text: str):
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected R,G,B numbers, got {text!r}") from None
    if len(values) != 3:
        raise argparse.ArgumentTypeError(f"expected three numbers R,G,B, got {text!r}")
    return values


def _enum(*choices):
    def parse(text):
        value = text.strip().lower()
        if value not in choices:
            raise argparse.ArgumentTypeError(f"choose from {', '.join(choices)} (got {text!r})")
        return value.upper().replace("-", "_")
    return parse


def _choices(*choices) -> str:
    return "{" + ",".join(choices) + "}"


def _scene(name: str) -> str:
    """Where the default of a shade setting comes from: the scene's Shading
    Lab settings (a new scene has ShadeParams' value)."""
    value = getattr(_DEFAULTS, name)
    if isinstance(value, tuple):
        value = ",".join(f"{v:g}" for v in value)
    elif isinstance(value, str) and value.isupper():            # an enum identifier
        value = value.lower().replace("_", "-")
    return f"default: the scene's Shading Lab setting ({value} in a new scene)"


def add_shade_arguments(p: argparse.ArgumentParser, leave_out=()) -> None:
    """The options of spec 8 shared by ``shade`` and ``compare``, but those
    whose destination is in ``leave_out`` (for example ``"supersample"``).
    Every default not stated comes from the scene's Shading Lab settings
    (``scene.shading_lab``), after ``--preset`` if one is given."""
    def opt(flag, **kwargs):
        dest = kwargs.setdefault("dest", flag[2:].replace("-", "_"))
        if dest not in leave_out:
            p.add_argument(flag, **kwargs)

    def enum(flag, text, *choices, dest=None):
        dest = dest or flag[2:].replace("-", "_")
        opt(flag, type=_enum(*choices), metavar=_choices(*choices), dest=dest, help=f"{text}; {_scene(dest)}")

    def number(flag, kind, metavar, text, dest=None):
        dest = dest or flag[2:].replace("-", "_")
        opt(flag, type=kind, metavar=metavar, dest=dest, help=f"{text}; {_scene(dest)}")

    opt("--object", metavar="NAME", help="the object to shade; default: the active object, else the only mesh")
    enum("--mode", "the shading model (auto: per face the cheapest within --tolerance)",
         "flat", "gouraud", "phong", "auto")
    number("--tolerance", float, "T", "Auto only: the largest error it may leave against Phong, per channel, "
                                      "linear, > 0")
    enum("--target", "where the result goes", "vertex-colors", "texture", "render")
    for name, what in (("ka", "ambient"), ("kd", "diffuse"), ("ks", "specular")):
        number(f"--{name}", float, "K", f"the {what} coefficient {name.capitalize()}, in [0, 1]")
    number("--shininess", float, "N", "the specular exponent n, in [0, 10000]")
    number("--kr", float, "K", "the mirror reflectance Kr, in [0, 1] (materials with their own settings keep theirs)")
    number("--reflection-depth", int, "N", "mirror bounces traced where Kr > 0, 0-8 (0: none)")
    number("--base-color", _rgb, "R,G,B", "the base colour Cd, linear")
    number("--specular-color", _rgb, "R,G,B", "the specular colour Cs, linear")
    number("--ambient", _rgb, "R,G,B", "the ambient light Ia, linear", dest="ambient_color")
    enum("--specular", "the specular term: phong (R.V)^n or blinn (N.H)^n", "phong", "blinn",
         dest="specular_model")
    enum("--normals", "the vertex normals: Blender's corner normals, or the mean, area- or angle-weighted "
                      "face normals", "blender", "mean", "area", "angle")
    enum("--attenuation", "fall-off with the distance d: none, or 1/d^2", "none", "inverse-square")
    enum("--units", "light intensity: each light's Shading Lab intensity, or Blender's power and strength "
                    "(to match Cycles)", "lecture", "physical")
    enum("--interpolation", "render only: perspective-correct, or the lecture's screen-space interpolation",
         "perspective", "affine")
    enum("--shadows", "off (the lecture's model), or ray-traced: a shadow ray per point and light",
         "off", "ray-traced")
    number("--area-samples", int, "N", "ray-traced shadows only: rays per point to an area light, 1-1024")
    enum("--visibility", "render only: what each sample sees, found by the rasterizer or by one ray from the "
                         "eye per sample", "raster", "rays")
    number("--resolution", int, "N", "texture only: the square image's size in texels, 1-16384")
    number("--supersample", int, "S", "render only: S x S samples per pixel, box-filtered, 1-16")
    number("--margin", int, "PX", "texture only: texels filled around the UV islands, 0-4096")
    number("--attribute", str, "NAME", "vertex colours only: the corner attribute written", dest="attribute_name")
    opt("--image", dest="image_name", metavar="NAME",
        help="texture or render only: the image written; default: the scene's Shading Lab setting, "
             "else 'ShadingLab <object>' (texture) or 'ShadingLab Render'")
    opt("--overwrite", action="store_true", default=None,
        help="replace an attribute or image of that name that Shading Lab did not make; "
             "default: the scene's Shading Lab setting (off in a new scene)")
    opt("--ignore-memory-limit", action="store_true", default=None,
        help="shade even when the estimated memory exceeds the memory available (the shade is otherwise "
             "refused before it starts); default: the scene's Shading Lab setting (off in a new scene)")
    opt("--preset", metavar="NAME",
        help="a bundled or user preset (for example 'Glossy Plastic'), applied to the scene's "
             "settings before the other options; default: none")


PARAM_OPTIONS = (
    "mode", "target", "ka", "kd", "ks", "kr", "reflection_depth", "shininess", "base_color", "specular_color",
    "ambient_color",
    "specular_model", "normals", "attenuation", "units", "interpolation", "visibility", "resolution",
    "supersample", "margin", "attribute_name", "image_name", "overwrite", "tolerance", "shadows", "area_samples",
    "ignore_memory_limit",
)


def params_from_args(scene, args) -> ShadeParams:
    """Scene settings, then the preset, then explicit options."""
    if getattr(args, "preset", None):
        from . import presets

        presets.apply_preset_by_name(scene, args.preset)
    params = scene.shading_lab.to_params()
    overrides = {k: getattr(args, k) for k in PARAM_OPTIONS if getattr(args, k, None) is not None}
    return params.with_overrides(**overrides).validate()


def open_scene(path: str):
    if not path.lower().endswith(".blend"):
        raise CliError(f"{path}: not a .blend file")
    if not os.path.isfile(path):
        raise CliError(f"{path}: no such file")
    try:
        bpy.ops.wm.open_mainfile(filepath=os.path.abspath(path), load_ui=False)
    except RuntimeError as err:
        raise CliError(f"{path}: cannot open: {str(err).strip().splitlines()[-1]}") from None
    return bpy.context.scene


def check_output_path(path: str | None, allowed=(".exr", ".png"), what="output") -> None:
    if path is None:
        return
    ext = os.path.splitext(path)[1].lower()
    if ext not in allowed:
        raise CliError(f"--{what} {path}: the file must end in {' or '.join(allowed)}")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise CliError(f"--{what} {path}: the folder {folder} does not exist")


def _file_mode(path: str) -> int:
    """The permission bits a plain ``open(path, "w")`` would leave: an
    existing file keeps its own, a new one gets 0666 minus the umask."""
    try:
        return os.stat(path).st_mode & 0o7777
    except OSError:
        mask = os.umask(0)          # reading the umask means setting it: put it straight back
        os.umask(mask)
        return 0o666 & ~mask


def write_atomic(path: str, writer) -> None:
    """Call ``writer(tmp_path)`` then rename onto ``path``; nothing is left on failure.

    ``tmp_path`` is a hidden, unique name beside ``path`` (same folder, so the
    rename stays on one file system and a .blend's relative paths stay right)
    that does not exist when the writer starts: a writer that backs up what
    it overwrites, as Blender's save does (``.blend1``), finds nothing to back
    up. The file gets the mode a plain ``open()`` would give (:func:`_file_mode`),
    not the private 0600 of a temporary file.
    """
    folder = os.path.dirname(os.path.abspath(path))
    ext = os.path.splitext(path)[1]
    fd, tmp = tempfile.mkstemp(prefix=".shading_lab-", suffix=ext, dir=folder)   # a unique name ...
    os.close(fd)
    os.remove(tmp)                                                               # ... not a file
    try:
        writer(tmp)
        if not os.path.isfile(tmp):
            raise OSError(f"{path}: nothing was written")
        os.chmod(tmp, _file_mode(path))
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def write_json(path: str, data: dict) -> None:
    def writer(tmp):
        with open(tmp, "w", encoding="utf-8") as f:
            json.dump(data, f, indent=2)
            f.write("\n")
    write_atomic(path, writer)


def save_blend(path: str) -> None:
    write_atomic(path, lambda tmp: bpy.ops.wm.save_as_mainfile(filepath=tmp, copy=True, check_existing=False))


def progress_printer(stream=None):
    """A progress callback that prints whole-ten percentages to stderr."""
    stream = stream or sys.stderr
    state = {"last": -1}

    def progress(fraction: float) -> bool:
        step = int(fraction * 10)
        if step > state["last"]:
            state["last"] = step
            print(f"shading_lab: {step * 10}%", file=stream, flush=True)
        return True
    return progress



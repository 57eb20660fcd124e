"""``blender --command shading_lab <subcommand> ...`` (spec 8).

Exit status 0 on success; on failure 1 and one line on stderr that begins
``shading_lab: error:``. Every input is checked before anything is written,
and files are written to a temporary name and renamed, so bad input never
leaves a half-written output file.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time

import bpy

from ..lib_shading.lighting import ShadingError
from . import shade
from .params import ShadeParams

COMMAND = "shading_lab"
_handle = None

#: Subcommands added by later features: name -> (add_arguments(parser), run(args)).
SUBCOMMANDS: dict = {}


def _compare_arguments(parser):
    from . import compare

    compare.add_arguments(parser)


def _compare_run(args):
    from . import compare

    return compare.run(args)


SUBCOMMANDS["compare"] = (_compare_arguments, _compare_run)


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


def add_shade_arguments(p: argparse.ArgumentParser) -> None:
    """The options of spec 8 shared by ``shade`` and ``compare``."""
    p.add_argument("--object", help="object to shade (default: the active object, else the only mesh)")
    p.add_argument("--mode", type=_enum("flat", "gouraud", "phong", "auto"))
    p.add_argument("--tolerance", type=float,
                   help="Auto mode: the largest error (per channel, linear) it may leave against Phong; > 0")
    p.add_argument("--target", type=_enum("vertex-colors", "texture", "render"))
    for name in ("ka", "kd", "ks"):
        p.add_argument(f"--{name}", type=float)
    p.add_argument("--shininess", type=float)
    p.add_argument("--base-color", type=_rgb)
    p.add_argument("--specular-color", type=_rgb)
    p.add_argument("--ambient", type=_rgb, dest="ambient_color")
    p.add_argument("--specular", type=_enum("phong", "blinn"), dest="specular_model")
    p.add_argument("--normals", type=_enum("blender", "mean", "area", "angle"))
    p.add_argument("--attenuation", type=_enum("none", "inverse-square"))
    p.add_argument("--units", type=_enum("lecture", "physical"))
    p.add_argument("--interpolation", type=_enum("perspective", "affine"))
    p.add_argument("--resolution", type=int)
    p.add_argument("--supersample", type=int)
    p.add_argument("--margin", type=int)
    p.add_argument("--attribute", dest="attribute_name")
    p.add_argument("--image", dest="image_name")
    p.add_argument("--overwrite", action="store_true", default=None)
    p.add_argument("--preset", help="a bundled or user preset name (for example 'Glossy Plastic')")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="blender --command shading_lab", description="Shading Lab from the command line")
    sub = parser.add_subparsers(dest="subcommand", parser_class=_Parser)
    p = sub.add_parser("shade", help="shade one object into vertex colours, a texture or a render")
    p.add_argument("scene", help="the .blend file to open")
    add_shade_arguments(p)
    p.add_argument("--output", help="FILE.exr or FILE.png: write the texture or render")
    p.add_argument("--save", help="OUT.blend: save the scene with the result in it")
    p.add_argument("--report", help="REPORT.json: write what was done")
    for name, (add_arguments, _run) in SUBCOMMANDS.items():
        add_arguments(sub.add_parser(name))
    return parser


PARAM_OPTIONS = (
    "mode", "target", "ka", "kd", "ks", "shininess", "base_color", "specular_color", "ambient_color",
    "specular_model", "normals", "attenuation", "units", "interpolation", "resolution", "supersample",
    "margin", "attribute_name", "image_name", "overwrite", "tolerance",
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


def write_atomic(path: str, writer) -> None:
    """Call ``writer(tmp_path)`` then rename onto ``path``; nothing is left on failure."""
    folder = os.path.dirname(os.path.abspath(path))
    ext = os.path.splitext(path)[1]
    fd, tmp = tempfile.mkstemp(prefix=".shading_lab-", suffix=ext, dir=folder)
    os.close(fd)
    try:
        writer(tmp)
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


def run_shade(args) -> int:
    check_output_path(args.save, (".blend",), "save")
    check_output_path(args.report, (".json",), "report")
    check_output_path(args.output)
    scene = open_scene(args.scene)
    params = params_from_args(scene, args)
    if args.output and params.target == "VERTEX_COLORS":
        raise CliError("--output writes a texture or render: use --target texture or --target render")
    obj = shade.pick_object(scene, bpy.context.view_layer, args.object)
    t0 = time.perf_counter()
    result = shade.shade_object(bpy.context, obj, params, progress=progress_printer())
    if args.output:
        from . import images

        images.write_result_file(result, args.output, write_atomic)
    if args.save:
        save_blend(args.save)
    if args.report:
        report = result.to_dict()
        report["seconds"]["command"] = time.perf_counter() - t0
        write_json(args.report, report)
    for warning in result.warnings:
        print(f"shading_lab: warning: {warning}", file=sys.stderr)
    if result.auto:
        print(f"shading_lab: {result.auto['summary']}")
    print(f"shading_lab: shaded '{result.object}' {result.mode.lower()} -> {result.output} "
          f"({result.triangles} triangles, {result.seconds['total']:.3f} s)")
    return 0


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


def main(argv) -> int:
    """Entry point of the registered command. Returns the exit status."""
    try:
        args = build_parser().parse_args(list(argv))
        if args.subcommand is None:
            raise CliError("name a subcommand: shade" + "".join(f", {n}" for n in SUBCOMMANDS))
        if args.subcommand == "shade":
            return run_shade(args)
        return SUBCOMMANDS[args.subcommand][1](args)
    except (CliError, ShadingError) as err:
        print(f"shading_lab: error: {err}", file=sys.stderr)
        return 1
    except Exception as err:  # an unexpected failure: still one line, exit 1
        import traceback

        if os.environ.get("SHADING_LAB_DEBUG"):
            traceback.print_exc()
        print(f"shading_lab: error: internal error: {type(err).__name__}: {err}", file=sys.stderr)
        return 1


def register():
    global _handle
    _handle = bpy.utils.register_cli_command(COMMAND, main)


def unregister():
    global _handle
    if _handle is not None:
        bpy.utils.unregister_cli_command(_handle)
        _handle = None

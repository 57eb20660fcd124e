"""``blender --command shading_lab <subcommand> ...`` (spec 8): the
registered command, its parser (``shade``, and the ``compare`` and ``bench``
subcommands of :mod:`.compare` and :mod:`.bench`) and the ``shade``
subcommand. The plumbing they share is in :mod:`.cli_common`.

Exit status 0 on success; on failure 1 and one line on stderr that begins
``shading_lab: error:``. Every input is checked before anything is written,
and files are written to a temporary name and renamed, so bad input never
leaves a half-written output file.
"""

from __future__ import annotations

import os
import sys
import time

import bpy

from ..lib_shading import allocator
from ..lib_shading.lighting import ShadingError
from . import bench, compare, shade
from .cli_common import (CliError, _Parser, add_shade_arguments, check_output_path, open_scene, params_from_args,
                         progress_printer, save_blend, write_atomic, write_json)

COMMAND = "shading_lab"
_handle = None

#: The subcommands besides ``shade``: name -> (help, add_arguments(parser), run(args)).
SUBCOMMANDS: dict = {
    "compare": ("render the camera view with Shading Lab and with Eevee and Cycles; write the images, "
                "the side-by-side sheet and the metrics", compare.add_arguments, compare.run),
    "bench": ("sweep flat, Gouraud, Phong and Auto over analytic scenes: time against error",
              bench.add_arguments, bench.run),
}


def build_parser() -> _Parser:
    parser = _Parser(prog="blender --command shading_lab", description=(
        "Shading Lab from the command line. Settings not given on the command line come from the "
        "scene's Shading Lab settings (scene.shading_lab), after --preset if one is given."))
    sub = parser.add_subparsers(dest="subcommand", parser_class=_Parser, metavar="{shade," + ",".join(SUBCOMMANDS) + "}")
    p = sub.add_parser("shade", help="shade one object into vertex colours, a texture or a render",
                       description="Shade one object into vertex colours, a texture or a render.")
    p.add_argument("scene", metavar="SCENE.blend", help="the .blend file to open (it is not changed)")
    add_shade_arguments(p)
    p.add_argument("--output", metavar="FILE.exr|FILE.png",
                   help="write the texture or render as a file (.exr linear float, .png sRGB 16 bit); default: none")
    p.add_argument("--save", metavar="OUT.blend", help="save the scene with the result in it; default: not saved")
    p.add_argument("--report", metavar="REPORT.json", help="write what was done (counts, seconds, warnings); "
                                                           "default: none")
    for name, (help_text, add_arguments, _run) in SUBCOMMANDS.items():
        add_arguments(sub.add_parser(name, help=help_text, description=help_text[0].upper() + help_text[1:] + "."))
    return parser


def run_shade(args) -> int:
    check_output_path(args.save, (".blend",), "save")
    check_output_path(args.report, (".json",), "report")
    check_output_path(args.output)
    allocator.one_heap()          # this process runs one shade: its threads share one heap (see there)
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


def main(argv) -> int:
    """Entry point of the registered command. Returns the exit status."""
    try:
        args = build_parser().parse_args(list(argv))
        if args.subcommand is None:
            raise CliError("name a subcommand: shade" + "".join(f", {n}" for n in SUBCOMMANDS))
        if args.subcommand == "shade":
            return run_shade(args)
        return SUBCOMMANDS[args.subcommand][2](args)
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

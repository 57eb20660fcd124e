"""``blender --command shading_lab bench [--quick] --output DIR``: the sweep.

Runs the speed-against-accuracy sweep of :mod:`lib_shading.evaluation.sweep`
on the analytic scenes (no Blender objects needed), printing one progress
line per point on stderr, and writes ``bench.json``, ``bench.csv`` and the
charts (``*.png``, with matplotlib if it is installed; the add-on itself does
not need it) into DIR. It ends with Auto's cost against Phong per target.
Follows the command-line rules of spec 8: exit 0 on success; on failure 1
and one ``shading_lab: error:`` line.
"""

from __future__ import annotations

import json
import os
import sys

from ..lib_shading.evaluation import sweep
from . import cli_common as cli


def add_arguments(p) -> None:
    p.description = "sweep flat, Gouraud, Phong and Auto over analytic scenes: time against error"
    p.add_argument("--quick", action="store_true",
                   help="a short sweep (well under 2 minutes); default: the full sweep")
    p.add_argument("--output", required=True, metavar="DIR",
                   help="where bench.json, bench.csv and the charts go (required)")
    p.add_argument("--no-charts", action="store_true",
                   help="write bench.json and bench.csv only; default: the charts too (with matplotlib)")
    p.add_argument("--markdown", metavar="FILE.md",
                   help="also write the report (tables, fits, machine) there; default: none")


def run(args) -> int:
    out = os.path.abspath(args.output)
    parent = os.path.dirname(out)
    if os.path.exists(out) and not os.path.isdir(out):
        raise cli.CliError(f"--output {args.output}: not a folder")
    if not os.path.isdir(parent):
        raise cli.CliError(f"--output {args.output}: the folder {parent} does not exist")
    if args.markdown:
        cli.check_output_path(args.markdown, (".md",), "markdown")
    os.makedirs(out, exist_ok=True)

    def progress(message):
        print(f"shading_lab: bench: {message}", file=sys.stderr, flush=True)

    result = sweep.run(quick=args.quick, progress=progress)
    cli.write_json(os.path.join(out, "bench.json"), result)

    def write_csv(tmp):
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(sweep.csv_text(result))
    cli.write_atomic(os.path.join(out, "bench.csv"), write_csv)
    charts = []
    if not args.no_charts:
        try:
            from ..lib_shading.evaluation import charts as charts_mod

            charts = charts_mod.write_all(result, out)
        except ImportError as err:
            print(f"shading_lab: warning: no charts ({err}); install matplotlib", file=sys.stderr)
    if args.markdown:
        md = os.path.abspath(args.markdown)
        rel = os.path.relpath(out, os.path.dirname(md))

        kept = _kept_sections(md)

        def write_md(tmp):
            with open(tmp, "w", encoding="utf-8") as f:
                f.write(sweep.markdown(result, rel))
                for section in kept:
                    f.write("\n" + section)
        cli.write_atomic(md, write_md)
    for key, fit in sorted(result["fits"].get("texture", {}).items()):
        print(f"shading_lab: bench: order {key}: {fit['order']:.2f} (r2 {fit['r2']:.3f}, "
              f"segments {fit['points'][0]}-{fit['points'][-1]})", file=sys.stderr)
    for target, c in result["auto_cost"].items():
        print(f"shading_lab: bench: Auto / Phong time, {target}: median {c['median']:.2f}, max {c['max']:.2f}, "
              f"{c['over_goal']} of {c['points']} points over {c['goal']:g}", file=sys.stderr)
    if not result["auto_within_tolerance"]:
        print("shading_lab: warning: Auto exceeded its tolerance on some scene (see bench.json)", file=sys.stderr)
    print(f"shading_lab: bench: {len(result['rows'])} points in {result['seconds']:.1f} s -> {out} "
          f"({len(charts)} charts)")
    return 0


def register():
    pass


def unregister():
    pass


#: Sections of the sweep's page that another benchmark writes (between these
#: markers); the sweep keeps them when it writes the page again.
KEPT_SECTIONS = (("<!-- raster vs rays: written by benchmarks/bench_rays.py -->", "<!-- end of raster vs rays -->"),)


def _kept_sections(path: str) -> list:
    """The :data:`KEPT_SECTIONS` of the page at ``path`` as it is now (text with their markers)."""
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read()
    except OSError:
        return []
    out = []
    for begin, end in KEPT_SECTIONS:
        if begin in text and end in text:
            out.append(text[text.index(begin):text.index(end) + len(end)] + "\n")
    return out

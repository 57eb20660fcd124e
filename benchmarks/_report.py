"""The benchmarks' shared writer of docs/performance.md.

Each ``benchmarks/bench_*.py`` run calls :func:`record` with its figures.
That replaces the benchmark's own section of docs/performance.md (one per
benchmark and Blender version) with the last run's figures, the machine it
ran on (CPU model, cores, Python, NumPy and Blender versions) and the command
that reproduces it; other sections are left as they are. The summary table
at the top of docs/performance.md, the performance table of README.md
(between its ``performance`` markers) and the render table of
docs/compare.md (between its ``render table`` markers) are rebuilt from the
sections' summary rows. Earlier runs live in git history, not in the file.
"""

from __future__ import annotations

import json
import os
import platform
import re
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PERFORMANCE = os.path.join(ROOT, "docs", "performance.md")
README = os.path.join(ROOT, "README.md")
COMPARE = os.path.join(ROOT, "docs", "compare.md")

HEADER = """# Performance

*Written by the benchmarks; not edited by hand.* Each `benchmarks/bench_*.py`
run replaces its own section below (one per benchmark and Blender version)
with the figures of its last run, the machine it ran on and the command that
reproduces it, and the summary table is rebuilt from the sections. Earlier
runs are in the git history of this file. Times are wall-clock seconds on a
machine that may be shared with other work (the load average is given):
read them as rough.
"""

SUMMARY_COLUMNS = ("Target", "Workload", "Ours", "Blender engine", "Ratio", "Blender", "Machine")
README_BEGIN = "<!-- performance table: written by benchmarks/_report.py -->"
README_END = "<!-- end of performance table -->"
COMPARE_BEGIN = "<!-- render table: written by benchmarks/_report.py -->"
COMPARE_END = "<!-- end of render table -->"
_SECTION = re.compile(r"<!-- bench (?P<key>[\w.-]+) -->\n(?P<body>.*?)<!-- end bench -->\n", re.S)
_SUMMARY = re.compile(r"<!-- summary (?P<json>\{.*?\}) -->")


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``, else ``platform``)."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine() -> dict:
    """The machine and software of this run."""
    import numpy

    info = {"cpu": cpu_model(), "cores": os.cpu_count(), "python": sys.version.split()[0],
            "numpy": numpy.__version__, "os": f"{platform.system()} {platform.machine()}"}
    bpy = sys.modules.get("bpy")
    info["blender"] = bpy.app.version_string if bpy is not None else None
    try:
        info["load"] = " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        info["load"] = "n/a"
    return info


def python() -> str:
    """The running Python as a reproducing command names it: relative to the
    project (``.venv/blender-5.3/bin/python``) when it lives there."""
    rel = os.path.relpath(os.path.abspath(sys.executable), ROOT)
    return rel if not rel.startswith("..") else "python"


def short_machine(m: dict) -> str:
    return f"{m['cpu']}, {m['cores']} cores"


def _blender_series(m: dict) -> str:
    return ".".join((m["blender"] or "no-bpy").split()[0].split(".")[:2])


def record(name: str, title: str, lines, command: str, summary=(), path: str = PERFORMANCE,
           readme: str | None = README, compare: str | None = None) -> str:
    """Replace the section of benchmark ``name`` for this Blender version in
    ``path`` (created if missing) and rebuild the summary tables.

    - ``title``: the section's heading (what is measured).
    - ``lines``: the figures, as Markdown lines.
    - ``command``: the command line that reproduces the run.
    - ``summary``: rows for the summary table, dicts with ``target``,
      ``workload``, ``ours``, ``engine`` and ``ratio`` (text as printed), and
      ``headline`` (True for the row README.md shows for its target).
    - ``compare``: the file whose render table is rebuilt (docs/compare.md
      when ``path`` is docs/performance.md, else none unless given).

    Returns the section's key.
    """
    m = machine()
    key = f"{name}-blender-{_blender_series(m)}"
    body = [f"## {title} (Blender {m['blender'] or 'n/a'})", ""]
    body += list(lines)
    body += ["", f"Machine: {m['cpu']}, {m['cores']} cores, {m['os']}; Python {m['python']}, NumPy {m['numpy']}, "
                 f"Blender {m['blender'] or 'n/a'}; load average {m['load']} after the run.", "",
             "Reproduce:", "", "```sh", command, "```", ""]
    for row in summary:
        row = dict(row, blender=m["blender"], machine=short_machine(m))
        body.append(f"<!-- summary {json.dumps(row, sort_keys=True)} -->")
    section = f"<!-- bench {key} -->\n" + "\n".join(body).rstrip("\n") + "\n<!-- end bench -->\n"

    sections = {}
    if os.path.exists(path):
        with open(path, encoding="utf-8") as f:
            sections = {mm["key"]: mm.group(0) for mm in _SECTION.finditer(f.read())}
    sections[key] = section
    _rebuild(sections, path, readme, compare or (COMPARE if path == PERFORMANCE else None))
    return key


TARGETS = ("Vertex colours", "Texture", "Render")


def _target_order(row: dict):
    t = row.get("target", "")
    return (TARGETS.index(t) if t in TARGETS else len(TARGETS), t)


def _rebuild(sections: dict, path: str, readme: str | None, compare: str | None = None) -> list:
    """Write ``path`` from its sections (by key) with the summary table (by
    target), README's table and the render table of ``compare``; returns
    the summary rows."""
    rows = [json.loads(s["json"]) for k in sorted(sections) for s in _SUMMARY.finditer(sections[k])]
    rows.sort(key=_target_order)                                   # stable: by Blender within a target
    text = HEADER + "\n## Summary\n\n" + _table(rows, SUMMARY_COLUMNS) + "\n" + "\n".join(
        sections[k] for k in sorted(sections))
    _write(path, text)
    if readme and os.path.exists(readme):
        update_readme(rows, readme, os.path.relpath(path, os.path.dirname(readme)))
    if compare and os.path.exists(compare):
        update_render_table(rows, compare)
    return rows


def _cells(row: dict, columns) -> list:
    keys = {"Target": "target", "Workload": "workload", "Ours": "ours", "Blender engine": "engine",
            "Ratio": "ratio", "Blender": "blender", "Machine": "machine"}
    return [str(row.get(keys[c], "")) for c in columns]


def _table(rows, columns) -> str:
    out = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    out += ["| " + " | ".join(_cells(r, columns)) + " |" for r in rows]
    return "\n".join(out) + "\n"


def readme_rows(rows) -> list:
    """One row per target: its headline row from the newest Blender that has one."""
    def version(r):
        return tuple(int(p) for p in re.findall(r"\d+", r.get("blender") or "0")[:3])

    best = {}
    for r in rows:
        if not r.get("headline"):
            continue
        t = r["target"]
        if t not in best or version(r) > version(best[t]):
            best[t] = r
    return sorted(best.values(), key=_target_order)


def update_readme(rows, readme: str = README, link: str = "docs/performance.md") -> bool:
    """Rewrite the table between README's performance markers; False (and
    nothing written) if the markers are not there."""
    with open(readme, encoding="utf-8") as f:
        text = f.read()
    a, b = text.find(README_BEGIN), text.find(README_END)
    if a < 0 or b < a:
        return False
    columns = ("Target", "Workload", "Ours", "Blender engine", "Ratio", "Machine")
    picked = readme_rows(rows)
    table = _table(picked, columns)
    versions = sorted({r["blender"] for r in picked if r.get("blender")})
    note = (f"\nBlender {', '.join(versions)}; every run, both Blenders and how to reproduce them: "
            f"[{link}]({link}).\n")
    _write(readme, text[:a + len(README_BEGIN)] + "\n" + table + note + text[b:])
    return True


def update_render_table(rows, path: str = COMPARE) -> bool:
    """Rewrite the table between the ``render table`` markers of ``path``:
    the render rows of every Blender, with the machine; False (and nothing
    written) if the markers are not there."""
    with open(path, encoding="utf-8") as f:
        text = f.read()
    a, b = text.find(COMPARE_BEGIN), text.find(COMPARE_END)
    if a < 0 or b < a:
        return False
    picked = [r for r in rows if r.get("target") == "Render"]
    table = _table(picked, ("Workload", "Ours", "Blender engine", "Ratio", "Blender", "Machine"))
    _write(path, text[:a + len(COMPARE_BEGIN)] + "\n" + table + text[b:])
    return True


def _write(path: str, text: str) -> None:
    tmp = path + ".tmp"
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
    os.replace(tmp, path)


def refresh(path: str = PERFORMANCE, readme: str = README, compare: str | None = COMPARE) -> int:
    """Rebuild the summary tables (docs/performance.md's, README's and
    docs/compare.md's render table) from the sections as they are; returns
    the number of summary rows."""
    with open(path, encoding="utf-8") as f:
        sections = {mm["key"]: mm.group(0) for mm in _SECTION.finditer(f.read())}
    return len(_rebuild(sections, path, readme, compare))


if __name__ == "__main__":
    print(f"_report: {refresh()} summary rows -> {README}")

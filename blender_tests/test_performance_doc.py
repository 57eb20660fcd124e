"""The benchmarks' writer of docs/performance.md (benchmarks/_report.py):
a run replaces its own section only, the summary is rebuilt from every
section, and README's table shows one row per target."""

import os
import sys

import bpy

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "benchmarks"))
import _report  # noqa: E402

README = f"""# R

text before
{_report.README_BEGIN}
old table
{_report.README_END}
text after
"""


def _row(target, ours, headline=True):
    return {"target": target, "workload": "w", "ours": ours, "engine": "Cycles 1 s", "ratio": "9x",
            "headline": headline}


def test_a_run_replaces_its_own_section_and_the_tables(tmp_path):
    perf, readme = str(tmp_path / "performance.md"), str(tmp_path / "README.md")
    with open(readme, "w", encoding="utf-8") as f:
        f.write(README)
    key = _report.record("texture", "Texture", ["first run"], "cmd 1", [_row("Texture", "1.000 s")], perf, readme)
    _report.record("vertex-colors", "Vertex", ["vc"], "cmd 2", [_row("Vertex colours", "0.100 s")], perf, readme)
    _report.record("texture", "Texture", ["second run"], "cmd 3",
                   [_row("Texture", "2.000 s"), _row("Texture", "0.500 s", headline=False)], perf, readme)
    text = open(perf, encoding="utf-8").read()
    assert key == f"texture-blender-{'.'.join(bpy.app.version_string.split('.')[:2])}"
    assert "second run" in text and "first run" not in text and "vc" in text
    assert text.count(f"<!-- bench {key} -->") == 1 and "cmd 3" in text and "cmd 1" not in text
    assert _report.cpu_model() in text and bpy.app.version_string in text
    summary = text.split("## Summary")[1].split("<!-- bench")[0]
    assert summary.count("| Texture |") == 2 and summary.count("| Vertex colours |") == 1
    out = open(readme, encoding="utf-8").read()
    assert out.startswith("# R\n\ntext before\n") and out.endswith("text after\n") and "old table" not in out
    table = out.split(_report.README_BEGIN)[1].split(_report.README_END)[0]
    assert table.index("| Vertex colours |") < table.index("| Texture |")
    assert "2.000 s" in table and "0.500 s" not in table


def test_readme_without_the_markers_is_left_alone(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("# R\n", encoding="utf-8")
    assert _report.update_readme([_row("Texture", "1 s")], str(readme)) is False
    assert readme.read_text(encoding="utf-8") == "# R\n"


def test_the_repository_readme_shows_what_docs_performance_holds():
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    readme = open(os.path.join(root, "README.md"), encoding="utf-8").read()
    perf = open(os.path.join(root, "docs", "performance.md"), encoding="utf-8").read()
    table = readme.split(_report.README_BEGIN)[1].split(_report.README_END)[0]
    rows = [line for line in table.splitlines() if line.startswith("| ") and not line.startswith("| Target")]
    assert rows
    for line in rows:
        target, _workload, ours, engine, ratio = [c.strip() for c in line.strip("|").split("|")][:5]
        assert ours in perf and engine.split()[-2] in perf and ratio in perf, line


def test_the_render_rows_go_into_the_comparison_guide(tmp_path):
    perf, readme, guide = (str(tmp_path / n) for n in ("performance.md", "README.md", "compare.md"))
    with open(readme, "w", encoding="utf-8") as f:
        f.write(README)
    with open(guide, "w", encoding="utf-8") as f:
        f.write(f"# C\n\nbefore\n{_report.COMPARE_BEGIN}\nold\n{_report.COMPARE_END}\nafter\n")
    _report.record("render", "Render", ["r"], "cmd", [_row("Render", "0.300 s")], perf, readme, guide)
    _report.record("texture", "Texture", ["t"], "cmd", [_row("Texture", "1.000 s")], perf, readme, guide)
    out = open(guide, encoding="utf-8").read()
    table = out.split(_report.COMPARE_BEGIN)[1].split(_report.COMPARE_END)[0]
    assert out.endswith("after\n") and "old" not in table
    assert "0.300 s" in table and "1.000 s" not in table and _report.cpu_model() in table


def test_the_comparison_guide_shows_what_docs_performance_holds():
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    guide = open(os.path.join(root, "docs", "compare.md"), encoding="utf-8").read()
    perf = open(os.path.join(root, "docs", "performance.md"), encoding="utf-8").read()
    table = guide.split(_report.COMPARE_BEGIN)[1].split(_report.COMPARE_END)[0]
    rows = [line for line in table.splitlines() if line.startswith("| ") and not line.startswith("| Workload")]
    assert len(rows) >= 1
    for line in rows:
        _workload, ours, engine, ratio = [c.strip() for c in line.strip("|").split("|")][:4]
        assert ours in perf and engine.split()[-2] in perf and ratio in perf, line

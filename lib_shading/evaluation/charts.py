"""The charts of the sweep (:mod:`.sweep`): time against error, convergence,
time against texels, and Auto's cost against Phong.

Rules every chart keeps (:func:`check_figure` verifies them):

- every axis is labelled, with its unit in brackets;
- no two tick labels of a figure overlap (log axes are labelled at 1, 2 and
  5 times a power of ten, or fewer, in plain numbers; minor ticks carry no
  label);
- nothing at float32 rounding is plotted: a series whose RMSE is at most
  :data:`sweep.ERROR_FLOOR` at every tessellation is "exact", named in a
  note on its panel (or, for a scene where every mode is exact, under the
  figure) and not drawn.

matplotlib is a development dependency: it is imported here, lazily, and
nothing else in Shading Lab needs it. An evaluation tool: the shader never
imports it.
"""

from __future__ import annotations

import os

from . import sweep

COLORS = {"FLAT": "#d62728", "GOURAUD": "#1f77b4", "PHONG": "#2ca02c", "AUTO": "#9467bd"}
SCENE_MARKERS = {"sphere": "o", "torus": "s", "plane": "^", "cube": "D"}
SCENE_COLORS = {"sphere": "#1f77b4", "torus": "#ff7f0e", "plane": "#2ca02c", "cube": "#7f7f7f"}
TOLERANCE_STYLES = ("-", "--", ":", "-.")
TIME_LABEL = "wall time [s]"
RMSE_LABEL = "RMSE vs analytic truth [linear RGB]"
TRIANGLES_LABEL = "triangles [count]"
RATIO_LABEL = "Auto time / Phong time [ratio]"
DPI = 110
#: Tick positions tried on a log axis, densest first, until no labels overlap.
LOG_SUBS = ((1.0, 2.0, 5.0), (1.0, 3.0), (1.0,))


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _label(mode, tol=None):
    return f"auto (tol {tol:g})" if mode == "AUTO" and tol is not None else mode.lower()


def _plain(value, _pos=None) -> str:
    """A tick value, short: 2e-5, 0.005, 0.2, 1, 20, 500, 5k, 200k, 2M."""
    if value <= 0:
        return ""
    if value < 1e-3:
        mantissa, exponent = f"{value:.0e}".split("e")
        return f"{mantissa}e{int(exponent)}"
    for scale, suffix in ((1e6, "M"), (1e3, "k")):
        if value >= scale:
            return f"{value / scale:g}{suffix}"
    return f"{value:g}"


def _is_exact(rows) -> bool:
    return bool(rows) and all(r["rmse"] <= sweep.ERROR_FLOOR for r in rows)


def _series(rows, target, scene):
    """``{(mode, tolerance): rows sorted by segments}``."""
    out = {}
    for r in rows:
        if r["target"] == target and r["scene"] == scene:
            out.setdefault((r["mode"], r.get("tolerance")), []).append(r)
    for k in out:
        out[k].sort(key=lambda r: r["segments"])
    return out


def _scenes(rows, target):
    """``(plotted, exact)``: scenes with some inexact series, scenes where every series is exact."""
    plotted, exact = [], []
    for scene in dict.fromkeys(r["scene"] for r in rows if r["target"] == target):
        series = _series(rows, target, scene)
        (exact if all(_is_exact(rs) for rs in series.values()) else plotted).append(scene)
    return plotted, exact


def _note(ax, lines):
    if lines:
        ax.text(0.02, 0.02, "\n".join(lines), transform=ax.transAxes, fontsize=7, va="bottom", ha="left",
                bbox=dict(boxstyle="round,pad=0.3", fc="white", ec="0.7", alpha=0.9))


def _footnote(fig, exact_scenes, what):
    if exact_scenes:
        fig.text(0.5, 0.005, f"Not plotted: {', '.join(exact_scenes)} ({what}): every mode exact "
                 f"(RMSE <= {sweep.ERROR_FLOOR:g}, float32 rounding) at every tessellation.",
                 ha="center", va="bottom", fontsize=8)


def _finish(fig, footnote: bool):
    rect = (0, 0.05 if footnote else 0, 1, 1)
    fig.tight_layout(rect=rect)
    _fit_log_ticks(fig)
    fig.tight_layout(rect=rect)      # again: the tick labels chosen above change the margins
    return fig


# ------------------------------------------------------------------ ticks

def _tick_boxes(fig, axis):
    renderer = fig.canvas.get_renderer()
    boxes = []
    for tick in axis.get_major_ticks():
        label = tick.label1
        if label.get_visible() and label.get_text() and _in_view(axis, tick.get_loc()):
            boxes.append(label.get_window_extent(renderer))
    return boxes


def _in_view(axis, loc) -> bool:
    lo, hi = sorted(axis.get_view_interval())
    return lo <= loc <= hi


def _overlaps(boxes, pad: float = 2.0) -> bool:
    for i, a in enumerate(boxes):
        for b in boxes[i + 1:]:
            if a.x0 < b.x1 + pad and b.x0 < a.x1 + pad and a.y0 < b.y1 + pad and b.y0 < a.y1 + pad:
                return True
    return False


def _fit_log_ticks(fig):
    """Label every log axis of ``fig`` at the densest of :data:`LOG_SUBS`
    whose labels do not overlap; minor ticks carry no label."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    pending = [axis for ax in fig.axes for axis in (ax.xaxis, ax.yaxis) if axis.get_scale() == "log"]
    for axis in pending:
        axis.set_minor_formatter(NullFormatter())
        axis.set_major_formatter(FuncFormatter(_plain))
    for k, subs in enumerate(LOG_SUBS):
        for axis in pending:
            axis.set_major_locator(LogLocator(base=10.0, subs=subs))
        fig.canvas.draw()
        if k + 1 < len(LOG_SUBS):
            pending = [axis for axis in pending if _overlaps(_tick_boxes(fig, axis))]
        if not pending:
            break


def check_figure(fig) -> list[str]:
    """What breaks the rules of this module in ``fig`` (empty: none): an axis
    without a label and unit, or tick labels that overlap (within an axis,
    or between the x and y labels of one panel)."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    width, height = fig.bbox.width, fig.bbox.height
    problems = []
    for k, ax in enumerate(fig.axes):
        for name, label in (("x", ax.get_xlabel()), ("y", ax.get_ylabel())):
            if not label or "[" not in label or "]" not in label:
                problems.append(f"panel {k}: the {name} axis has no label with a unit ({label!r})")
        xb, yb = _tick_boxes(fig, ax.xaxis), _tick_boxes(fig, ax.yaxis)
        if _overlaps(xb):
            problems.append(f"panel {k}: x tick labels overlap")
        if _overlaps(yb):
            problems.append(f"panel {k}: y tick labels overlap")
        if _overlaps(xb + yb, pad=0.0):
            problems.append(f"panel {k}: x and y tick labels overlap")
        texts = [ax.xaxis.label, ax.yaxis.label, ax.title] + ax.texts
        texts += [t.label1 for axis in (ax.xaxis, ax.yaxis) for t in axis.get_major_ticks()
                  if t.label1.get_visible() and t.label1.get_text() and _in_view(axis, t.get_loc())]
        legend = ax.get_legend()
        boxes = [(t.get_text(), t.get_window_extent(renderer)) for t in texts if t.get_text()]
        if legend is not None:
            boxes.append(("the legend", legend.get_window_extent(renderer)))
        for text, box in boxes:
            if box.x0 < -0.5 or box.y0 < -0.5 or box.x1 > width + 0.5 or box.y1 > height + 0.5:
                problems.append(f"panel {k}: {text!r} is cut off by the figure's edge")
    return problems


# ------------------------------------------------------------------ charts

def _error_panel(ax, title, xlabel, notes):
    """Log-log axes of an RMSE panel: title, labels, grid, legend, the notes."""
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_title(title, fontsize=10)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(RMSE_LABEL)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="upper right")
    _note(ax, notes)


def _per_scene(result, target, xlabel, draw):
    """One RMSE panel per scene of ``target`` with an inexact mode, drawn by
    ``draw(ax, scene) -> notes``; scenes exact in every mode go in the footnote."""
    plt = _plt()
    scenes, exact_scenes = _scenes(result["rows"], target)
    if not scenes:
        return None
    fig, axes = plt.subplots(1, len(scenes), figsize=(4.4 * len(scenes), 4.2), squeeze=False, dpi=DPI)
    size = _size_text(result, target)
    for ax, scene in zip(axes[0], scenes):
        _error_panel(ax, f"{scene}: {size}", xlabel, draw(ax, scene))
    _footnote(fig, exact_scenes, target)
    return _finish(fig, bool(exact_scenes))


def time_vs_error(result, target="texture"):
    """One panel per scene with an inexact mode: RMSE against time, per mode,
    and the Pareto front of the plotted points."""

    def draw(ax, scene):
        series = _series(result["rows"], target, scene)
        auto_tols = [t for m, t in series if m == "AUTO"]
        notes, shown = [], []
        for (mode, tol), rs in sorted(series.items(), key=lambda kv: (kv[0][0], kv[0][1] or 0)):
            if _is_exact(rs):
                fastest = min(r["seconds"] for r in rs)
                notes.append(f"{_label(mode, tol)}: exact at every tessellation (from {fastest:.3g} s)")
                continue
            rs = [r for r in rs if r["rmse"] > sweep.ERROR_FLOOR]
            main = mode != "AUTO" or tol == max(auto_tols)
            ax.plot([r["seconds"] for r in rs], [r["rmse"] for r in rs], "-" if main else "--", marker="o", ms=3,
                    color=COLORS[mode], alpha=1.0 if main else 0.55, label=_label(mode, tol))
            shown += rs
        front = sorted((shown[i] for i in sweep.pareto(shown)), key=lambda r: r["seconds"])
        if front:
            ax.step([r["seconds"] for r in front], [r["rmse"] for r in front], where="post", color="k", lw=0.8)
            ax.scatter([r["seconds"] for r in front], [r["rmse"] for r in front], s=40, facecolors="none",
                       edgecolors="k", zorder=5, label="Pareto front")
        return notes

    return _per_scene(result, target, TIME_LABEL, draw)


def convergence(result, target="texture"):
    """One panel per scene with an inexact mode: RMSE against triangles per
    mode, with the fitted order."""
    import numpy as np

    rows = result["rows"]
    fits = result["fits"].get(target, {})

    def draw(ax, scene):
        notes = []
        for mode in sweep.MODES:
            rs = sorted((r for r in rows if r["target"] == target and r["scene"] == scene and r["mode"] == mode),
                        key=lambda r: r["triangles"])
            if not rs:
                continue
            if _is_exact(rs):
                notes.append(f"{mode.lower()}: exact at every tessellation")
                continue
            rs = [r for r in rs if r["rmse"] > sweep.ERROR_FLOOR]
            fit = fits.get(f"{scene}/{mode}")
            label = mode.lower() + (f": order {fit['order']:.2f} in h" if fit else "")
            ax.plot([r["triangles"] for r in rs], [r["rmse"] for r in rs], "o-", ms=3, color=COLORS[mode],
                    label=label)
            if fit:
                seg = np.array(fit["points"], dtype=float)
                tri = np.interp(seg, [r["segments"] for r in rs], [r["triangles"] for r in rs])
                ax.plot(tri, fit["constant"] * seg ** (-fit["order"]), ":", color="k", lw=1)
        return notes

    return _per_scene(result, target, TRIANGLES_LABEL, draw)


def scaling(result):
    """Time against covered texels of the bake, per mode."""
    plt = _plt()
    rows = [r for r in result["rows"] if r["target"] == "texture-scaling"]
    if not rows:
        return None
    fig, ax = plt.subplots(figsize=(5.4, 4.2), dpi=DPI)
    for mode in sweep.MODES + ("AUTO",):
        rs = sorted((r for r in rows if r["mode"] == mode), key=lambda r: r["texels"])
        if rs:
            ax.plot([r["texels"] for r in rs], [r["seconds"] for r in rs], "o-", ms=3, color=COLORS[mode],
                    label=_label(mode, rs[0].get("tolerance")))
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_title(f"bake time against texels (sphere, {rows[0]['triangles']} triangles)", fontsize=10)
    ax.set_xlabel("covered texels [count]")
    ax.set_ylabel(TIME_LABEL + ": bake_texture")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    return _finish(fig, False)


def auto_cost(result):
    """Auto's time over Phong's at every point: texture, render, and against
    texels. Colour: the scene; line style: the tolerance."""
    plt = _plt()
    rows = [r for r in result["rows"] if r["mode"] == "AUTO" and "vs_phong_seconds" in r]
    targets = [t for t in ("texture", "render", "texture-scaling") if any(r["target"] == t for r in rows)]
    if not targets:
        return None
    from matplotlib.lines import Line2D

    goal = sweep.AUTO_COST_GOAL
    fig, axes = plt.subplots(1, len(targets), figsize=(4.6 * len(targets), 4.6), squeeze=False, dpi=DPI)
    titles = {"texture": f"bake, {_square(result['config']['resolution'])}",
              "render": f"render, {_square(result['config']['render_size'])}",
              "texture-scaling": "bake against texels"}
    for ax, target in zip(axes[0], targets):
        rs = [r for r in rows if r["target"] == target]
        xkey = "texels" if target == "texture-scaling" else "triangles"
        scenes = list(dict.fromkeys(r["scene"] for r in rs))
        tols = sorted({r["tolerance"] for r in rs})
        styles = dict(zip(tols, TOLERANCE_STYLES))
        for scene in scenes:
            for tol in tols:
                s = sorted((r for r in rs if r["scene"] == scene and r["tolerance"] == tol), key=lambda r: r[xkey])
                ax.plot([r[xkey] for r in s], [r["vs_phong_seconds"] for r in s], styles[tol],
                        marker=SCENE_MARKERS.get(scene, "o"), ms=4, color=SCENE_COLORS.get(scene, "k"))
        ax.axhline(goal, color="k", ls="--", lw=1)
        ax.axhline(1.0, color="0.75", ls="-", lw=1)
        values = [r["vs_phong_seconds"] for r in rs]
        ax.set_ylim(0.0, max(goal * 1.1, max(values) * 1.08))
        ax.set_xscale("log")
        over = sum(v > goal for v in values)
        ax.set_title(f"{titles[target]}: {over} of {len(values)} over {goal:g}", fontsize=10)
        ax.set_xlabel("covered texels [count]" if xkey == "texels" else TRIANGLES_LABEL)
        ax.set_ylabel(RATIO_LABEL)
        ax.grid(True, which="both", alpha=0.3)
        handles = [Line2D([], [], color=SCENE_COLORS.get(sc, "k"), marker=SCENE_MARKERS.get(sc, "o"), ls="",
                          label=sc) for sc in scenes]
        if len(tols) > 1:
            handles += [Line2D([], [], color="0.3", ls=styles[t], label=f"tol {t:g}") for t in tols]
        else:
            handles += [Line2D([], [], color="0.3", ls="-", label=f"tolerance {tols[0]:g}")]
        handles += [Line2D([], [], color="k", ls="--", lw=1, label=f"goal: at most {goal:g}")]
        ax.legend(handles=handles, fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=4,
                  frameon=False)
    return _finish(fig, False)


def _square(n) -> str:
    return f"{n}\u00b2"


def _size_text(result, target) -> str:
    cfg = result["config"]
    if target == "render":
        return f"render {_square(cfg['render_size'])}"
    return f"texture {_square(cfg['resolution'])}"


def figures(result) -> dict:
    """``{file name: figure}`` of every chart the result has data for."""
    out = {"time_vs_error_texture.png": time_vs_error(result, "texture"),
           "convergence_texture.png": convergence(result, "texture"),
           "scaling_texture.png": scaling(result),
           "auto_cost.png": auto_cost(result)}
    if result.get("render"):
        out["time_vs_error_render.png"] = time_vs_error(result, "render")
        out["convergence_render.png"] = convergence(result, "render")
    return {name: fig for name, fig in out.items() if fig is not None}


def write_all(result, folder) -> list[str]:
    """Write every chart into ``folder``; returns the paths."""
    plt = _plt()
    paths = []
    for name, fig in figures(result).items():
        path = os.path.join(folder, name)
        fig.savefig(path, dpi=DPI)
        plt.close(fig)
        paths.append(path)
    return paths

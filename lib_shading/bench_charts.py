"""Charts of the sweep. matplotlib is a dev dependency: it is
imported here, lazily, and nothing else in Shading Lab needs it."""

from __future__ import annotations

import os

from . import bench_sweep

COLORS = {"FLAT": "#d62728", "GOURAUD": "#1f77b4", "PHONG": "#2ca02c", "AUTO": "#9467bd"}


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _label(mode, tol=None):
    return f"auto (tol {tol:g})" if mode == "AUTO" else mode.lower()


def _series(rows, target, scene):
    """{(mode, tol): rows sorted by segments}."""
    out = {}
    for r in rows:
        if r["target"] == target and r["scene"] == scene:
            out.setdefault((r["mode"], r.get("tolerance")), []).append(r)
    for k in out:
        out[k].sort(key=lambda r: r["segments"])
    return out


def time_vs_error(result, path, target="texture"):
    plt = _plt()
    rows = result["rows"]
    scenes = [s for s in dict.fromkeys(r["scene"] for r in rows if r["target"] == target)]
    fig, axes = plt.subplots(1, len(scenes), figsize=(4.2 * len(scenes), 4.0), squeeze=False)
    for ax, scene in zip(axes[0], scenes):
        series = _series(rows, target, scene)
        pts = [r for rs in series.values() for r in rs if r["rmse"] > 0]
        for (mode, tol), rs in sorted(series.items(), key=lambda kv: (kv[0][0], kv[0][1] or 0)):
            rs = [r for r in rs if r["rmse"] > 0]
            if not rs:
                continue
            style = "--" if mode == "AUTO" and tol != max((t for m, t in series if m == "AUTO"), default=tol) else "-"
            ax.plot([r["seconds"] for r in rs], [r["rmse"] for r in rs], style, marker="o", ms=3,
                    color=COLORS[mode], alpha=0.6 if style == "--" else 1.0, label=_label(mode, tol))
        front = sorted((pts[i] for i in bench_sweep.pareto(pts)), key=lambda r: r["seconds"])
        if front:
            ax.step([r["seconds"] for r in front], [r["rmse"] for r in front], where="post", color="k", lw=0.8)
            ax.scatter([r["seconds"] for r in front], [r["rmse"] for r in front], s=40, facecolors="none",
                       edgecolors="k", zorder=5, label="Pareto front")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(f"{scene} ({target})")
        ax.set_xlabel("wall time (s)")
        ax.set_ylabel("RMSE vs analytic truth")
        ax.grid(True, which="both", alpha=0.3)
        if not pts:
            ax.text(0.5, 0.5, "every mode exact\n(error 0)", ha="center", transform=ax.transAxes)
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def convergence(result, path, target="texture"):
    plt = _plt()
    rows = result["rows"]
    fits = result["fits"].get(target, {})
    scenes = [s for s in dict.fromkeys(r["scene"] for r in rows if r["target"] == target) if s != "cube"]
    fig, axes = plt.subplots(1, len(scenes), figsize=(4.2 * len(scenes), 4.0), squeeze=False)
    for ax, scene in zip(axes[0], scenes):
        for mode in bench_sweep.MODES:
            rs = sorted((r for r in rows if r["target"] == target and r["scene"] == scene and r["mode"] == mode
                         and r["rmse"] > bench_sweep.ERROR_FLOOR), key=lambda r: r["triangles"])
            if not rs:
                continue
            fit = fits.get(f"{scene}/{mode}")
            label = mode.lower() + (f": order {fit['order']:.2f} in h" if fit else "")
            ax.plot([r["triangles"] for r in rs], [r["rmse"] for r in rs], "o-", ms=3, color=COLORS[mode],
                    label=label)
            if fit:
                import numpy as np

                seg = np.array(fit["points"], dtype=float)
                tri = np.interp(seg, [r["segments"] for r in rs], [r["triangles"] for r in rs])
                ax.plot(tri, fit["constant"] * seg ** (-fit["order"]), ":", color="k", lw=1)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(f"{scene} ({target})")
        ax.set_xlabel("triangles")
        ax.set_ylabel("RMSE vs analytic truth")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def scaling(result, path):
    plt = _plt()
    rows = [r for r in result["rows"] if r["target"] == "texture-scaling"]
    fig, ax = plt.subplots(figsize=(5.0, 4.0))
    for mode in bench_sweep.MODES + ("AUTO",):
        rs = sorted((r for r in rows if r["mode"] == mode), key=lambda r: r["texels"])
        if rs:
            ax.plot([r["texels"] for r in rs], [r["seconds"] for r in rs], "o-", ms=3, color=COLORS[mode],
                    label=_label(mode, rs[0].get("tolerance")))
    ax.set_xscale("log")
    ax.set_yscale("log")
    seg = rows[0]["segments"] if rows else ""
    ax.set_title(f"time against texels (sphere, {seg} segments)")
    ax.set_xlabel("covered texels")
    ax.set_ylabel("wall time (s): raster + shade")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_all(result, folder) -> list[str]:
    """Write every chart into ``folder``; returns the paths."""
    paths = []
    jobs = [("time_vs_error_texture.png", lambda p: time_vs_error(result, p, "texture")),
            ("convergence_texture.png", lambda p: convergence(result, p, "texture")),
            ("scaling_texture.png", lambda p: scaling(result, p))]
    if result.get("render"):
        jobs += [("time_vs_error_render.png", lambda p: time_vs_error(result, p, "render")),
                 ("convergence_render.png", lambda p: convergence(result, p, "render"))]
    for name, fn in jobs:
        path = os.path.join(folder, name)
        fn(path)
        paths.append(path)
    return paths

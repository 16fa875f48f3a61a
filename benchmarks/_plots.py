"""The benchmarks' matplotlib figures (Agg, written as PNG files): each benchmark's ``main``
imports this module once its arguments are parsed, so its ``--help`` loads no matplotlib."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # before pyplot: no display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import FormatStrFormatter, NullFormatter  # noqa: E402


def poses_curve(rows: list[dict], path: Path) -> None:
    """benchmarks.poses_curve's figure: pose errors (max rotation, deg; max centre, mm) against the
    median TOC error (box units), log-log; a failed recovery is a red line at its TOC error."""
    ok = [r for r in rows if "failed" not in r and r["toc error (median)"] > 0]
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    ax.loglog([r["toc error (median)"] for r in ok], [r["rotation deg (max)"] for r in ok], "o-", label="rotation (deg, max)")
    ax.loglog([r["toc error (median)"] for r in ok], [r["centre mm (max)"] for r in ok], "s-", label="centre (mm, max)")
    for r in rows:
        if "failed" in r:
            ax.axvline(r["toc error (median)"], color="red", alpha=0.4)
    ax.axhline(1.0, color="C0", ls=":")  # the 1 deg
    ax.axhline(5.0, color="C1", ls=":")  # and 5 mm
    ax.set_xlabel("TOC error, median (box units); red: poses failed")
    ax.set_title("Poses from TOC matches alone (no reference in view)")
    ax.legend()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def learning_curve(curves: dict[str, list[dict]], path: str) -> None:
    """benchmarks.learning_curve's figure: TOC error, normal error (deg) and mask IoU against
    core-hours of training, one line per curve, with the goals dashed."""
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    xs = []
    for name, rows in curves.items():
        x = [max(r["core_h"], 1e-4) for r in rows]
        xs += x
        for ax, key in zip(axes, ("toc_err_median", "normal_err_median_deg", "mask_iou")):
            ax.plot(x, [r.get(key) for r in rows], marker="o", label=name)
    narrow = bool(xs) and max(xs) < 10 * min(xs)  # under a decade: label the minor ticks too, plainly
    for ax, title in zip(axes, ("TOC error median (box units)", "normal error median (deg)", "mask IoU")):
        ax.set_xscale("log")
        ax.xaxis.set_major_formatter(FormatStrFormatter("%g"))
        ax.xaxis.set_minor_formatter(FormatStrFormatter("%g") if narrow else NullFormatter())
        ax.set_xlabel("core-hours of training")
        ax.set_title(title)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_yscale("log")
    axes[1].set_yscale("log")
    axes[0].axhline(0.02, color="k", ls="--", lw=0.8, label="goal 0.02")
    axes[1].axhline(10.0, color="k", ls="--", lw=0.8)
    axes[2].axhline(0.95, color="k", ls="--", lw=0.8)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")
    plt.close(fig)


def measurements(rows: list[dict], path: Path, keys, methods, names: dict, limit: float) -> Path:
    """benchmarks.measurements' figure: signed error (mm) per measurement (``keys``), one marker
    per scene and method (``methods``, then the fused values with their error bars; ``names``
    their labels), predictions from the sheet's cameras left, oracle calibrated right; errors
    beyond +-``limit`` mm are drawn on the edge as triangles."""
    groups = [g for g in (("sheet", "pred"), ("calibrated", "pred"), ("sheet", "oracle"), ("calibrated", "oracle"))
              if any((r["cameras"], r["inputs"]) == g for r in rows)]
    fig, axes = plt.subplots(1, len(groups), figsize=(4.2 * len(groups), 4.2), sharey=True, squeeze=False)
    colours = {"o": "tab:blue", "sfm": "tab:orange", "sfm+o": "tab:green", "fused": "black"}
    for ax, g in zip(axes[0], groups):
        for j, method in enumerate((*methods, "fused")):
            sel = [r for r in rows if (r["cameras"], r["inputs"]) == g and r["method"] == method]
            x = np.array([keys.index(r["key"]) + 0.18 * (j - 1.5) for r in sel])
            err = np.array([r["value"] - r["truth"] for r in sel])
            shown = np.clip(err, -limit, limit)  # beyond the axes: drawn on its edge as a triangle
            if method == "fused":
                ax.errorbar(x, shown, yerr=[r["sigma"] or 0 for r in sel], fmt="o", color="black", ms=4,
                            capsize=2, label="fused +- 1 bar")
            else:
                ax.plot(x, shown, "o", color=colours[method], ms=4, alpha=0.7, label=names[method])
            out = np.abs(err) > limit
            ax.plot(x[out], shown[out], "^", color=colours[method], ms=7, alpha=0.7)
        ax.axhline(0, color="grey", lw=0.8)
        ax.set_xticks(range(len(keys)), [k[:-3].replace("_", "\n") for k in keys], fontsize=7)
        ax.set_title(f"{g[1]}, cameras {g[0]}", fontsize=9)
        ax.set_ylim(-limit - 3, limit + 3)
    axes[0][0].set_ylabel("measured - true (mm)")
    axes[0][-1].legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path

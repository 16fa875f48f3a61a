"""The sections of the demo report, each built from files in the demo folder.

Each ``*_section`` function returns an HTML fragment; a source that is missing gives a
short "not available" note instead, so a partial demo still yields a readable report.
Images are embedded as base64 PNG (:func:`pipeline.report_figures.png_data_uri`).
"""
from __future__ import annotations

import html
import json
from pathlib import Path

import numpy as np

from PIL import Image

from foot.io.mesh_io import load_mesh
from foot.io.shards import iter_shard
from foot.scene.folder import Scene
from pipeline import report_figures as fig

MEASURE_KEYS = (("length_mm", "foot length"), ("ball_width_mm", "ball width"),
                ("heel_width_mm", "heel width"), ("ball_girth_mm", "ball girth"),
                ("instep_height_mm", "instep height"), ("arch_height_mm", "arch height"))
METRIC_KEYS = (("chamfer_mm", "mm"), ("normal_deg", "deg"))
INPUT_WORDS = {"pred": "network predictions", "oracle": "oracle labels (ground truth)"}
METHOD_WORDS = {"sfm": "FOCUS-SfM", "o": "FOCUS-O", "sfm+o": "FOCUS-SfM+O"}


def esc(x) -> str:
    """``x`` as HTML-escaped text."""
    return html.escape(str(x))


def missing(what: str) -> str:
    """The report's note that ``what`` is not available (HTML)."""
    return f'<p class="missing">Not available: {esc(what)}.</p>'


def img_tag(img, caption: str = "", width: int | None = None, cls: str = "tile") -> str:
    """``<figure>`` with an embedded PNG (scaled to ``width`` pixels when given) and a caption."""
    pic = fig.fit_width(img, width) if width else img
    cap = f"<figcaption>{esc(caption)}</figcaption>" if caption else ""
    return (f'<figure class="{cls}"><img src="{fig.png_data_uri(pic)}" width="{pic.width}" '
            f'height="{pic.height}" alt="{esc(caption)}">{cap}</figure>')


def read_json(path: Path):
    """Parsed JSON, or None when missing or malformed."""
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None


def fmt(x, digits: int = 2) -> str:
    """A number with ``digits`` decimals, or a dash for None / NaN."""
    return "–" if x is None or not np.isfinite(x) else f"{x:.{digits}f}"


# ---- training samples ---------------------------------------------------------------------
def first_samples(shards: Path, n: int) -> list:
    """The first ``n`` ``(key, maps, label)`` of the shards in ``shards`` (sorted by name; maps
    float32 as :func:`foot.io.shards.iter_shard` gives them: ``rgb (H, W, 3)`` linear, ``toc``, ``mask``...)."""
    out = []
    for tar in sorted(Path(shards).glob("shard-*.tar")):
        for sample in iter_shard(tar):
            out.append(sample)
            if len(out) >= n:
                return out
    return out


def sample_words(label: dict) -> str:
    """'scan_05, left foot, pitch -27 deg, ...' from a shard label (synth's ``foot`` record)."""
    foot = label.get("foot") if isinstance(label.get("foot"), dict) else label
    words = [str(foot.get("scan", label.get("scan_id", "scan ?"))), f"{foot.get('side', '?')} foot"]
    pose = foot.get("pose") if isinstance(foot.get("pose"), dict) else {}
    words += [f"{k} {np.degrees(v):.0f} deg" for k, v in pose.items() if isinstance(v, (int, float))]
    return ", ".join(words)


def shipped_section(facts_path: Path) -> str:
    """The shipped checkpoint the demo predicted with: its training facts and held-out metrics."""
    facts = read_json(facts_path)
    if not facts:
        return missing(f"the shipped checkpoint's facts ({facts_path})")
    m = facts.get("metrics") or {}
    rows = [("training step", facts.get("step")), ("samples seen", m.get("samples_seen")),
            ("training time", f"{(facts.get('train_s') or 0) / 3600:.2f} h"),
            ("held-out scans", ", ".join(facts.get("val_scans") or [])),
            ("TOC error median (box)", m.get("toc_err_median")), ("mask IoU", m.get("mask_iou")),
            ("normal error median (deg)", m.get("normal_err_median_deg")),
            ("command", facts.get("command")), ("note", facts.get("note"))]
    body = "".join(f"<tr><td>{esc(k)}</td><td>{esc(v if not isinstance(v, float) else f'{v:.4g}')}</td></tr>"
                   for k, v in rows if v not in (None, ""))
    return (f"<p>Predictions come from the shipped checkpoint <code>{esc(facts_path.with_suffix('.ckpt').name)}"
            f"</code> (<code>make demo-train</code> trains one here instead).</p>"
            f'<table class="numbers">{body}</table>')


def training_section(shards: Path, n: int, tile_px: int, shipped: Path | None = None) -> str:
    """Training samples of the demo's own dataset, or (none rendered) the shipped checkpoint."""
    samples = first_samples(shards, n) if Path(shards).is_dir() else []
    if not samples and shipped is not None:
        return shipped_section(shipped)
    if not samples:
        return missing(f"training shards in {shards}")
    rows = []
    for key, maps, label in samples:
        mask = maps.get("mask")
        tiles = [img_tag(Image.fromarray(fig.linear_to_srgb(maps["rgb"])), "RGB", tile_px),
                 img_tag(fig.toc_image(maps["toc"]), "TOC", tile_px),
                 img_tag(fig.normal_image(maps["normal"], mask), "normal", tile_px),
                 img_tag(fig.gray_image(mask), "mask", tile_px)]
        what = f"sample {key}: {sample_words(label)}"
        rows.append(f'<div class="row"><div class="rowlabel">{esc(what)}</div>{"".join(tiles)}</div>')
    return "".join(rows)


# ---- predictions beside ground truth ------------------------------------------------------
def spread(names: list, k: int) -> list:
    """``k`` names spread evenly over ``names`` (all when fewer)."""
    if len(names) <= k:
        return list(names)
    return [names[i] for i in np.linspace(0, len(names) - 1, k).round().astype(int)]


def prediction_section(scene_dir: Path, n_views: int, tile_px: int) -> str:
    """HTML of up to ``n_views`` views with predictions and oracle labels side by side (RGB,
    mask, TOC, normals), tiles ``tile_px`` wide; a note when the scene has none."""
    try:
        scene = Scene(scene_dir)
        names = [v for v in scene.names() if scene.has("pred", v) and scene.has("oracle", v)]
    except (FileNotFoundError, ValueError) as e:
        return missing(f"eval scene ({e})")
    if not names:
        return missing(f"predictions and oracle maps in {scene_dir}")
    rows = []
    for name in spread(names, n_views):
        gt, pr = scene.oracle(name), scene.pred(name)
        std = np.linalg.norm(pr.get("toc_std", np.zeros_like(pr["toc"])), axis=-1)
        fg = std[pr["mask"] >= 0.5]
        top = float(max(np.percentile(fg, 95) if fg.size else 0.0, 1e-3))  # colour scale of this view
        tiles = [img_tag(Image.fromarray(scene.image(name)), "input image", tile_px),
                 img_tag(fig.toc_image(gt["toc"]), "TOC, truth", tile_px),
                 img_tag(fig.toc_image(pr["toc"]), "TOC, predicted", tile_px),
                 img_tag(fig.heat_image(std, top, pr["mask"]), f"TOC std (0-{top:.3f})", tile_px),
                 img_tag(fig.normal_image(gt["normal"], gt["mask"]), "normal, truth", tile_px),
                 img_tag(fig.normal_image(pr["normal"], pr["mask"]), "normal, predicted", tile_px),
                 img_tag(fig.gray_image(pr["mask"]), "mask probability", tile_px)]
        rows.append(f'<div class="row"><div class="rowlabel">view {esc(name)}</div>{"".join(tiles)}</div>')
    return "".join(rows)


# ---- reconstructions ------------------------------------------------------------------------
def recon_entries(recon_dir: Path) -> list[dict]:
    """``recon/METHOD-INPUTS/`` folders: ``{"name", "method", "inputs", "folder"}``, sorted."""
    out = []
    for d in Path(recon_dir).glob("*") if Path(recon_dir).is_dir() else []:
        if d.is_dir() and not d.name.startswith(".") and "-" in d.name:
            method, _, inputs = d.name.rpartition("-")
            out.append({"name": d.name, "method": method, "inputs": inputs, "folder": d})
    rank = lambda words, k: list(words).index(k) if k in words else len(words)  # noqa: E731
    return sorted(out, key=lambda e: (rank(INPUT_WORDS, e["inputs"]), rank(METHOD_WORDS, e["method"]), e["name"]))


def label(entry: dict) -> str:
    """'FOCUS-SfM from predictions' and the like for a reconstruction entry."""
    return (f"{METHOD_WORDS.get(entry['method'], entry['method'])} from "
            f"{INPUT_WORDS.get(entry['inputs'], entry['inputs'])}")


def mesh_section(entries: list[dict], gt_mesh, vmax_mm: float, size: int) -> str:
    """HTML of the true mesh ``gt_mesh`` (verts (V, 3) metres, faces (F, 3)) and each
    reconstruction (top, medial, lateral views, coloured by distance to the truth up to
    ``vmax_mm`` mm), ``size`` pixels per view."""
    if gt_mesh is None:
        return missing("ground-truth mesh (scene/mesh.obj)")
    parts = [img_tag(fig.mesh_views(*gt_mesh, None, vmax_mm, size), "ground truth (top, medial, lateral)",
                     cls="mesh")]
    for e in entries:
        path = e["folder"] / "mesh.ply"
        if not path.is_file():
            parts.append(missing(f"{label(e)}: {path}"))
            continue
        v, f = load_mesh(path)
        err = fig.vertex_errors_mm(v, *gt_mesh)
        cap = (f"{label(e)}: distance of each vertex to the true surface, mean {err.mean():.2f} mm, "
               f"median {np.median(err):.2f} mm, {len(v)} vertices")
        parts.append(img_tag(fig.mesh_views(v, f, err, vmax_mm, size), cap, cls="mesh"))
    parts.append(img_tag(fig.colorbar(vmax_mm), f"error colour scale (errors above {vmax_mm:g} mm saturate)",
                         cls="colorbar"))
    return "".join(parts)


def recon_seconds(timing: dict):
    """Wall seconds of a run's ``timing.json`` without its evaluation stages (None if unknown)."""
    total = (timing.get("total") or {}).get("wall_s")
    if total is None:
        return None
    return total - sum(v.get("wall_s", 0.0) for k, v in (timing.get("stages") or {}).items()
                       if k.split(".")[0] == "eval")


def metrics_section(entries: list[dict]) -> str:
    """The paper-style table: chamfer (mm) and normal error (deg), mean / median / RMSE."""
    rows = []
    for e in entries:
        m = read_json(e["folder"] / "metrics.json")
        t = read_json(e["folder"] / "timing.json") or {}
        if not m:
            continue
        m = m.get("mesh", m)  # reconstruct writes {"mesh": ..., "points": ...}
        cells = [f"<td>{fmt(m.get(k, {}).get(s))}</td>" for k, _ in METRIC_KEYS for s in ("mean", "median", "rmse")]
        wall = recon_seconds(t)
        rows.append(f'<tr data-run="{esc(e["name"])}"><th>{esc(METHOD_WORDS.get(e["method"], e["method"]))}</th>'
                    f'<td>{esc(e["inputs"])}</td>{"".join(cells)}<td>{fmt(wall, 1)}</td></tr>')
    if not rows:
        return missing("metrics (recon/*/metrics.json)")
    head = ('<tr><th rowspan="2">method</th><th rowspan="2">inputs</th><th colspan="3">chamfer error (mm)</th>'
            '<th colspan="3">normal error (deg)</th><th rowspan="2">time (s)<br>w/o eval</th></tr>'
            '<tr><th>mean</th><th>median</th><th>RMSE</th><th>mean</th><th>median</th><th>RMSE</th></tr>')
    return f'<table id="metrics" class="numbers">{head}{"".join(rows)}</table>'


# ---- measurements ---------------------------------------------------------------------------
def measurement_section(measure_dir: Path, entries: list[dict], width: int) -> str:
    """Table of the foot measurements of the true mesh and of each reconstruction, and the
    landmark picture of the true mesh."""
    cols = [("truth", Path(measure_dir) / "truth")] + [(e["name"], Path(measure_dir) / e["name"]) for e in entries]
    words = {e["name"]: f"{METHOD_WORDS.get(e['method'], e['method'])} ({e['inputs']})" for e in entries}
    data = [(name, read_json(d / "measurements.json")) for name, d in cols]
    failed = [words.get(n, n) for n, m in data if not m]
    data = [(n, m) for n, m in data if m]
    if not data:
        return missing(f"measurements in {measure_dir}")
    head = "".join(f"<th>{esc(words.get(n, n))}</th>" for n, _ in data)
    rows = "".join(f"<tr><th>{esc(word)} (mm)</th>" + "".join(f"<td>{fmt(m.get(k), 1)}</td>" for _, m in data)
                   + "</tr>" for k, word in MEASURE_KEYS)
    parts = [f'<table id="measurements" class="numbers"><tr><th></th>{head}</tr>{rows}</table>']
    if failed:
        parts.append(f'<p class="note">Could not be measured (see logs/measure.log): {esc(", ".join(failed))}.</p>')
    for name, d in cols[:2]:
        png = d / "landmarks.png"
        if png.is_file():
            with Image.open(png) as im:
                pic = im.convert("RGB")
            parts.append(img_tag(pic, f"landmarks on the {name} mesh", width, cls="landmarks"))
    return "".join(parts)


# ---- timings --------------------------------------------------------------------------------
def timing_section(stamps_dir: Path, order: list[str], ran: dict) -> str:
    """Wall time of each stage as last run, and whether this ``make demo`` ran or skipped it."""
    rows, total = [], 0.0
    for name in order:
        s = read_json(Path(stamps_dir) / f"{name}.json")
        if not s or s.get("status") != "done":
            rows.append(f"<tr><th>{esc(name)}</th><td>–</td><td>not run</td></tr>")
            continue
        total += s.get("wall_s", 0.0)
        rows.append(f"<tr><th>{esc(name)}</th><td>{fmt(s.get('wall_s'), 1)}</td>"
                    f"<td>{esc(ran.get(name, 'done earlier'))}</td></tr>")
    rows.append(f"<tr><th>total</th><td>{fmt(total, 1)}</td><td></td></tr>")
    return ('<table id="timings" class="numbers"><tr><th>stage</th><th>wall time (s)</th>'
            f'<th>this run</th></tr>{"".join(rows)}</table>')

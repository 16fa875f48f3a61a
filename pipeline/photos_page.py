"""What a person reads from the photos command: shoe sizes from the length, the measurement
files (JSON, CSV), the mesh (PLY, STL) and the page (``index.html``: warnings, photos and
predictions, the foot from above with its landmarks, the measurements with error bars).
Lengths in millimetres; meshes in metres as ``reconstruct`` writes them."""
from __future__ import annotations

import csv
import html
import io
import json
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image

from foot.geometry.mesh import cut_below
from foot.io.atomic import write_json_atomic, write_text_atomic
from foot.io.mesh_io import load_mesh
from pipeline.report_figures import mesh_views
from pipeline.report_sections import img_tag


#: shoe sizes from foot length L (mm) with a 15 mm toe allowance on the last (ISO 9407
#: Mondopoint is the foot length itself, rounded to 5 mm)
ALLOWANCE_MM = 15.0


def shoe_sizes(length_mm: float) -> dict[str, float]:
    """EU (Paris points of 2/3 cm), UK and US (barleycorns of 1/3 inch; to half sizes) and
    Mondopoint (mm, int) sizes of a foot ``length_mm`` long (keys EU, UK, US_men, US_women, Mondopoint)."""
    last = length_mm + ALLOWANCE_MM
    uk = last / (25.4 / 3) - 25.0
    return {"EU": round(last / (20 / 3) * 2) / 2, "UK": round(uk * 2) / 2, "US_men": round((uk + 1) * 2) / 2,
            "US_women": round((uk + 2.5) * 2) / 2, "Mondopoint": int(5 * round(length_mm / 5))}


def size_range(length_mm: float, sigma_mm: float) -> dict:
    """Each size of :func:`shoe_sizes` over the foot length +- its error bar (mm): the size
    where both ends agree, else the range ``"LO-HI"``."""
    lo, mid, hi = (shoe_sizes(length_mm + d) for d in (-sigma_mm, 0.0, sigma_mm))
    return {k: mid[k] if lo[k] == hi[k] else f"{lo[k]}-{hi[k]}" for k in mid}


def write_measurements(measure_json: Path, out: Path) -> dict:
    """``out/measurements.json`` and ``.csv`` from measure's output (mm), with shoe sizes, the
    error bars (one sigma, mm) where measure gives them and the sizes they span; returns the
    JSON's dict (``sizes``, ``size_range`` added)."""
    m = json.loads(measure_json.read_text())
    bars, sources = m.get("error_bars_mm", {}), m.get("sources", {})
    m["sizes"] = shoe_sizes(float(m["length_mm"]))
    m["size_range"] = size_range(float(m["length_mm"]), float(bars.get("length_mm", 0.0)))
    write_json_atomic(out / "measurements.json", m, indent=2)
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["measurement", "value", "error_bar_1sigma", "range", "source"])
    for k, v in m.items():
        if k.endswith("_mm") and isinstance(v, (int, float)):
            bar = bars.get(k)
            w.writerow([k, f"{v:.1f}", "" if bar is None else f"{bar:.1f}",
                        "" if bar is None else f"{v - bar:.1f}-{v + bar:.1f}", sources.get(k, "")])
    if isinstance(m.get("arch_index"), float):  # dimensionless (reconstruct.footprint)
        w.writerow(["arch_index", f"{m['arch_index']:.3f}", "", "", ""])
    for k, v in m["sizes"].items():
        w.writerow([f"size_{k}", v, "", m["size_range"][k], "length_mm"])
    write_text_atomic(out / "measurements.csv", buf.getvalue())
    return m


def export_mesh(ply: Path, out: Path) -> None:
    """``foot.ply`` (a copy of ``ply``, metres) and ``foot.stl`` (millimetres, as orthotics labs
    expect) in ``out``."""
    mesh = trimesh.load(ply, process=False)
    (out / "foot.ply").write_bytes(ply.read_bytes())
    mm = mesh.copy()
    mm.apply_scale(1000.0)
    mm.export(out / "foot.stl")


def foot_part(ply: Path, measurements: dict) -> tuple[np.ndarray, np.ndarray]:
    """The mesh below the measurement height (``settings.cut``, metres, default 0.10; the leg
    left out): (verts (V, 3) metres, faces (F, 3)) by :func:`foot.geometry.mesh.cut_below`."""
    verts, faces = load_mesh(ply)
    cut = float(measurements.get("settings", {}).get("cut", 0.10))
    return cut_below(np.asarray(verts, float), np.asarray(faces), cut)


def measurement_rows(m: dict) -> str:
    """Table rows: each measurement (mm) with its error bar and the method it comes from."""
    bars, sources = m.get("error_bars_mm", {}), m.get("sources", {})
    rows = []
    for k, v in m.items():
        if k.endswith("_mm") and isinstance(v, (int, float)):
            bar = f" &plusmn; {bars[k]:.1f}" if k in bars else ""
            rows.append(f"<tr><td>{html.escape(k[:-3].replace('_', ' '))}</td><td>{v:.1f}{bar} mm</td>"
                        f"<td>{html.escape(sources.get(k, ''))}</td></tr>")
    if isinstance(m.get("arch_index"), float):
        rows.append(f"<tr><td>arch index (Cavanagh-Rodgers)</td><td>{m['arch_index']:.3f}</td><td></td></tr>")
    return "".join(rows)


def sizes_line(m: dict) -> str:
    """The sizes, as the range the length's error bar spans where it spans two."""
    sizes = m.get("size_range") or m["sizes"]
    return " &middot; ".join(f"{html.escape(k)} {html.escape(str(v))}" for k, v in sizes.items())


def side_text(report: dict) -> str:
    """'left foot (the TOC orientation: 97 % of foot pixels vote left)', 'left foot (the
    predictor: p(left) 0.93)' or 'right foot (the TOC fit)' from poses.json."""
    source, side = report.get("side_source"), report["side"]
    if source == "TOC orientation":
        p = report["p_left_orientation"]
        how = f"the TOC orientation: {100 * (p if side == 'left' else 1 - p):.0f} % of foot pixels vote {side}"
    elif source == "predictor":
        how = f"the predictor: p(left) {report['p_left']:.2f}"
    else:
        how = "the TOC fit"
    return f"{side} foot ({how})"


def page(out: Path, names: list[str], report: dict, measurements: dict, method: str,
         warnings: tuple = ()) -> Path:
    """``out/index.html``: the warnings, photos and predictions, the mesh from above and the
    side, measurements (read from ``out``: ``rgb/``, ``pred/previews/``, ``foot.ply``,
    ``measure/landmarks.png``); returns its path."""
    rows = []
    for n in names:
        tiles = [img_tag(Image.open(out / "rgb" / f"{n}.png"), n, 200)]
        prev = out / "pred" / "previews" / f"{n}.png"
        if prev.is_file():
            tiles.append(img_tag(Image.open(prev), "prediction", 600))
        rows.append('<div class="row">' + "".join(tiles) + "</div>")
    verts, faces = foot_part(out / "foot.ply", measurements)
    views = img_tag(mesh_views(verts, faces, None, 10.0, 300), "top, medial, lateral", 900)
    landmarks = out / "measure" / "landmarks.png"
    if landmarks.is_file():
        views += img_tag(Image.open(landmarks), "landmarks", 900)
    meas, sizes = measurement_rows(measurements), sizes_line(measurements)
    text = f"""<!doctype html><html><head><meta charset="utf-8"><title>Foot from photos</title>
<style>body{{font-family:sans-serif;margin:24px}} .row{{display:flex;gap:8px;margin:6px 0}}
figure{{margin:0}} td{{padding:2px 10px}}</style></head><body>
<h1>Foot reconstruction from {len(names)} photos</h1>
<p>{html.escape(report.get('warning') or '')}</p>
{''.join(f'<p class="warning">warning: {html.escape(w)}</p>' for w in warnings)}
<p>Registered {len(report['registered'])} photos ({report['reprojection_px']:.2f} px reprojection error,
cameras from {html.escape(str(report.get('pose_source', 'toc')))}),
{side_text(report)}; left out: {html.escape(str(report['unregistered'] or 'none'))}. Mesh: {method}.</p>
<h2>Mesh</h2><div class="row">{views}</div>
<h2>Measurements</h2><p>One-sigma error bars from the spread of FOCUS-O and FOCUS-SfM,
calibrated on <code>python -m benchmarks.measurements</code>; definitions: ISO 7250-1 foot length
and breadth, ball girth over the first and fifth metatarsal heads (ISO/TS 19408), sizes from
the length (ISO 9407 Mondopoint).</p>
{f'<p class="warning">warning: {html.escape(measurements["warning"])}</p>' if measurements.get("warning") else ""}
<table>{meas}</table><p>Sizes: {sizes}</p>
<h2>Photos and predictions</h2>{''.join(rows)}
</body></html>"""
    write_text_atomic(out / "index.html", text)
    return out / "index.html"

"""The demo's self-contained HTML report, and its check in headless Chromium.

``python -m pipeline.report [demo=DIR] [screenshot=true|false]`` (re)builds
``DIR/report.html`` from a demo folder (:class:`pipeline.demo_config.DemoLayout`) and,
when Chromium is installed, saves ``DIR/screenshot.png``. The page embeds every picture as
base64 PNG and loads nothing else, so it opens offline. A small inline script marks each
image with its decoded size (``data-decoded="WxH"``) once the page has loaded, which the
tests read back from Chromium's DOM.
"""
from __future__ import annotations

import datetime
import html
import json
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

from foot.resources import SHIPPED_PREDICTOR_FACTS
from pipeline import report_sections as sec
from foot.config import from_cli, from_dict
from foot.errors import cli_errors
from foot.scene.folder import Scene
from pipeline.demo_config import DemoLayout, ReportSettings
from foot.io.atomic import atomic_path, write_text_atomic

STAGE_ORDER = ("assets", "dataset", "train", "scene", "predict", "reconstruct", "measure")

CSS = """
body { font-family: system-ui, sans-serif; margin: 24px; color: #222; max-width: 1400px; }
h1 { margin-bottom: 0; } h2 { border-bottom: 1px solid #ccc; margin-top: 32px; }
.row { display: flex; flex-wrap: wrap; align-items: flex-start; gap: 6px; margin: 6px 0; }
.rowlabel { flex-basis: 100%; font-size: 12px; color: #555; }
figure { margin: 0; } figcaption { font-size: 12px; color: #444; max-width: 800px; }
figure.mesh { margin: 10px 0; }
table.numbers { border-collapse: collapse; margin: 8px 0; }
table.numbers td, table.numbers th { border: 1px solid #bbb; padding: 3px 8px; text-align: right; }
table.numbers th { background: #f2f2f2; }
.missing { color: #a33; } .note { color: #555; font-size: 14px; max-width: 900px; }
"""

SCRIPT = """
window.addEventListener('load', function () {
  var ok = 0, imgs = document.images;
  for (var i = 0; i < imgs.length; i++) {
    var im = imgs[i], good = im.complete && im.naturalWidth > 0;
    im.setAttribute('data-decoded', good ? im.naturalWidth + 'x' + im.naturalHeight : 'no');
    if (good) ok++;
  }
  document.body.setAttribute('data-images-decoded', ok + '/' + imgs.length);
});
"""

EXPLAIN = """
<p class="note"><b>Chamfer error</b>: both meshes are cut 10 cm above the floor, 10,000 points
are sampled uniformly by area on each, and every sample is paired with the closest point of
the other surface; over the 20,000 pairs the table gives the mean, median and root mean square
distance in millimetres. <b>Normal error</b> is the angle between the surface normals of the
same pairs, in degrees. Lower is better for both. The paper (FOCUS, Boyne &amp; Cipolla, 3DV
2025) trains its network far longer on a far larger synthetic set; this demo trains a small
network for minutes on a few hundred images of seven stand-in scans, so expect much larger
errors from predictions than from the oracle labels.</p>
<p class="note"><b>Inputs</b>: <i>pred</i> reconstructs from the trained network's TOC, normal
and mask predictions; <i>oracle</i> from the ground-truth labels rendered with the scene, the
best case a perfect network would reach (it isolates the reconstruction from the learning).
<b>FOCUS-SfM</b> matches TOC values across views, triangulates and meshes the oriented points
with screened Poisson (the unseen sole is not recovered well); <b>FOCUS-O</b> fits the
parametric foot model to the correspondences, so it is watertight but limited by the model's
shape space.</p>
<p class="note"><b>Colour maps</b>: the mesh pictures colour each vertex by its distance to the
true surface (colour bar below them). TOC pictures show template coordinates x, y, z as red,
green, blue; normal pictures map right, up and towards-the-camera to red, green and blue.
<b>Measurements</b> are taken on each mesh in the world frame (floor Z = 0) by
<code>python -m reconstruct.measure</code>; the difference between a column and the truth
is the measurement error.</p>
"""


MORE = '<p class="note">How these are computed: <a href="#explain">what the numbers mean</a>.</p>'


def page(title: str, sections: list[tuple[str, str, str]], subtitle: str = "") -> str:
    """The whole HTML document from ``(id, heading, fragment)`` sections."""
    body = "".join(f'<section id="{i}"><h2>{html.escape(h)}</h2>{frag}</section>' for i, h, frag in sections)
    return (f'<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>'
            f"<style>{CSS}</style><script>{SCRIPT}</script></head><body><h1>{html.escape(title)}</h1>"
            f'<p class="note">{html.escape(subtitle)}</p>{body}</body></html>')


def build_report(layout: DemoLayout, settings: ReportSettings = ReportSettings(),
                 ran: Optional[dict] = None, stage_order=STAGE_ORDER) -> Path:
    """Write ``layout.report`` (atomically) from the demo folder; returns its path. Missing
    sources give "not available" notes, not errors.

    ``ran`` maps stage names to what this run did with them ('ran', 'skipped (...)').
    """
    entries = sec.recon_entries(layout.recon)
    try:
        gt = Scene(layout.scene).gt_mesh() if layout.scene.is_dir() else None
    except (FileNotFoundError, ValueError):
        gt = None
    cfg = sec.read_json(layout.config)
    when = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    held = cfg.get("held_out", "?") if cfg else "?"
    failed = sec.read_json(layout.recon / "errors.json") or {}
    notes = "".join(f'<p class="missing">Reconstruction from {html.escape(k)} failed: {html.escape(v)}</p>'
                    for k, v in failed.items())
    sections = [
        ("metrics-section", "Reconstruction accuracy", sec.metrics_section(entries) + notes + MORE),
        ("meshes", "Reconstructed meshes and their errors",
         sec.mesh_section(entries, gt, settings.error_max_mm, settings.mesh_px)),
        ("predictions", "Predictions beside ground truth (held-out eval scene)",
         sec.prediction_section(layout.scene, settings.eval_views, settings.tile_px)),
        ("training", "The predictor", sec.training_section(layout.shards, settings.train_samples,
                                                           settings.tile_px, SHIPPED_PREDICTOR_FACTS)),
        ("measurements-section", "Foot measurements",
         sec.measurement_section(layout.measure, entries, 2 * settings.mesh_px)),
        ("timings-section", "Time per stage", sec.timing_section(layout.stamps, list(stage_order), ran or {})),
        ("explain", "What the numbers mean", EXPLAIN),
        ("config", "Configuration", "<pre>" + html.escape(json.dumps(cfg, indent=1)) + "</pre>"
         if cfg else sec.missing("config.json")),
    ]
    text = page("FOCUS foot reconstruction: demo report", sections,
                f"Built {when} from {layout.root}. Eval scene: held-out scan {held}.")
    write_text_atomic(layout.report, text)
    return layout.report


# ---- headless Chromium ----------------------------------------------------------------------
def chromium() -> Optional[str]:
    """Path of a Chromium executable (Debian's ``chromium``), or None."""
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return "/usr/bin/chromium" if Path("/usr/bin/chromium").is_file() else None


def _chromium(args: list[str], timeout: float) -> subprocess.CompletedProcess:
    exe = chromium()
    if exe is None:
        raise FileNotFoundError("chromium is not installed (apt-get install chromium; `make browser` does it)")
    with tempfile.TemporaryDirectory(prefix="chromium-") as profile:
        argv = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                "--disable-background-networking", "--disable-component-update", "--disable-sync",
                "--hide-scrollbars", f"--user-data-dir={profile}", "--virtual-time-budget=10000", *args]
        res = subprocess.run(argv, capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL)
    if res.returncode != 0:
        raise RuntimeError(f"chromium failed (exit {res.returncode}): {res.stderr[-2000:]}")
    return res


def dump_dom(html_path: Path, timeout: float = 120) -> str:
    """The DOM of a page after its load handlers ran, as Chromium serialises it;
    FileNotFoundError without Chromium, RuntimeError when it fails."""
    return _chromium(["--dump-dom", Path(html_path).resolve().as_uri()], timeout).stdout


def screenshot(html_path: Path, png_path: Path, window=(1280, 2400), timeout: float = 120) -> Path:
    """Save a PNG screenshot of the page's top ``window`` (width, height) pixels (atomic);
    returns ``png_path``. FileNotFoundError without Chromium, RuntimeError when it fails."""
    png_path = Path(png_path)
    with atomic_path(png_path, ".png") as tmp:
        _chromium([f"--screenshot={tmp}", f"--window-size={int(window[0])},{int(window[1])}",
                   Path(html_path).resolve().as_uri()], timeout)
        if not tmp.is_file() or tmp.stat().st_size == 0:
            raise RuntimeError(f"chromium wrote no screenshot of {html_path}")
    return png_path


USAGE = """usage: python -m pipeline.report [demo=DIR] [screenshot=true|false]

Rebuild DIR/report.html (default DIR: demo) from a demo folder written by
`python -m pipeline.demo`, and save DIR/screenshot.png with headless Chromium when it is
installed and screenshot=true (the default).
"""


@dataclass(frozen=True)
class ReportArgs:
    """The report command's arguments."""

    demo: str = "demo"
    """The demo folder (``python -m pipeline.demo``'s out=) to rebuild DIR/report.html of."""
    screenshot: bool = True
    """Also save DIR/screenshot.png with headless Chromium (when it is installed)."""


def main(argv=None) -> int:
    """``python -m pipeline.report demo=DIR``: the demo's report page; exit status 0, 1 when
    the folder is missing, 2 on a bad argument or file (one ``error:`` line each)."""
    with cli_errors():
        args = from_cli(ReportArgs, sys.argv[1:] if argv is None else argv, USAGE)
    layout = DemoLayout(Path(args.demo))
    if not layout.root.is_dir():
        raise SystemExit(f"error: demo folder not found: {layout.root}")
    with cli_errors():
        cfg = sec.read_json(layout.config) or {}
        settings = from_dict(ReportSettings, cfg.get("report", {}))
        path = build_report(layout, settings)
        print(f"wrote {path}")
        if args.screenshot and chromium():
            print(f"wrote {screenshot(path, layout.screenshot, settings.window)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

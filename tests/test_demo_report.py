"""The demo report: built from a small fake demo folder, then loaded in headless Chromium."""
from __future__ import annotations

import base64
import io
import json
import re

import numpy as np
import pytest
from PIL import Image

from foot.io.exr import encode_maps
from foot.geometry.metrics import evaluate
from foot.io.mesh_io import save_mesh
from foot.scene.folder import Scene
from foot.scene.cameras import write_cameras
from foot.io.shards import write_shard
from reconstruct import measure as measure_cli
from pipeline.demo_config import DemoLayout, ReportSettings
from pipeline.report import build_report, chromium, dump_dom, screenshot
from tests.helpers.synthetic import ellipsoid, label_maps, ring_cameras

W, H = 60, 80
RUNS = ("o-oracle", "sfm-pred")


def _fake_shards(folder, rng):
    cams = ring_cameras(3, f=70.0, width=W, height=H)
    v, f, toc = ellipsoid(subdivisions=3)
    samples = []
    for i, (cam, maps) in enumerate(zip(cams, label_maps(v, f, toc, cams))):
        maps["rgb"] = (rng.uniform(0, 1, (H, W, 3)) * 0.3 + 0.5 * maps["mask"][..., None]).astype(np.float32)
        samples.append({"__key__": f"s{i:05d}", "exr": encode_maps(maps),
                        "json": {"foot": {"scan": f"scan_0{i}", "side": "right", "pose": {"pitch": 0.5}}}})
    write_shard(folder, 0, samples)


def _fake_scene(folder, rng):
    """Ellipsoid 'foot': cameras, images, oracle maps, noisy predictions, mesh.obj."""
    v, f, toc = ellipsoid(subdivisions=4)
    cams = ring_cameras(4, f=70.0, width=W, height=H)
    maps = label_maps(v, f, toc, cams)
    images = [(np.clip(m["mask"][..., None] * [200, 150, 120] + 20, 0, 255)).astype(np.uint8) for m in maps]
    write_cameras(folder, cams, images)
    scene = Scene(folder)
    for cam, m in zip(cams, maps):
        scene.write_maps("oracle", cam.name, m)
        noisy = {k: m[k] for k in ("mask", "toc", "normal")}
        noisy["toc"] = (m["toc"] + rng.normal(0, 0.01, m["toc"].shape) * m["mask"][..., None]).astype(np.float32)
        noisy["toc_std"] = np.full_like(m["toc"], 0.01) * m["mask"][..., None]
        noisy["normal_unc"] = np.full_like(m["mask"], 5.0)
        scene.write_maps("pred", cam.name, noisy)
    save_mesh(folder / "mesh.obj", v, f)
    return v, f


def _fake_recon(layout, gt):
    v, f = gt
    for name, scale in zip(RUNS, (1.0, 1.03)):
        d = layout.recon / name
        d.mkdir(parents=True)
        rv = v * scale
        rv[:, 2] -= rv[:, 2].min()
        save_mesh(d / "mesh.ply", rv, f)
        (d / "metrics.json").write_text(json.dumps({"mesh": evaluate((rv, f), gt, n=2000)}))
        timing = {"stages": {"eval": {"wall_s": 0.5}}, "total": {"wall_s": 1.5, "cpu_s": 1.4}}
        (d / "timing.json").write_text(json.dumps(timing))
        assert measure_cli.main([f"mesh={d / 'mesh.ply'}", f"out={layout.measure / name}"]) == 0
    assert measure_cli.main([f"mesh={layout.scene / 'mesh.obj'}", f"out={layout.measure / 'truth'}"]) == 0


def _fake_stamps(layout):
    layout.stamps.mkdir(parents=True)
    for i, name in enumerate(("assets", "dataset", "train")):
        (layout.stamps / f"{name}.json").write_text(json.dumps({"status": "done", "wall_s": 10.0 * (i + 1)}))


@pytest.fixture(scope="module")
def fake_demo(tmp_path_factory):
    rng = np.random.default_rng(5)
    layout = DemoLayout(tmp_path_factory.mktemp("demo"))
    _fake_shards(layout.shards, rng)
    gt = _fake_scene(layout.scene, rng)
    _fake_recon(layout, gt)
    _fake_stamps(layout)
    layout.config.write_text(json.dumps({"held_out": "scan_07"}))
    settings = ReportSettings(train_samples=2, eval_views=2, tile_px=60, mesh_px=120, error_max_mm=5.0)
    build_report(layout, settings, ran={"train": "ran"})
    return layout


def _decoded_images(text):
    """Every embedded PNG of a page, decoded with Pillow."""
    uris = re.findall(r'src="data:image/png;base64,([^"]+)"', text)
    return [Image.open(io.BytesIO(base64.b64decode(u))) for u in uris]


def test_report_is_self_contained_and_complete(fake_demo):
    text = fake_demo.report.read_text()
    assert "http://" not in text and "https://" not in text  # opens offline
    images = _decoded_images(text)
    # 2 samples x 4 + 2 views x 7 + (truth + 2 runs) meshes + colour bar + 2 landmark pictures
    assert len(images) == 8 + 14 + 3 + 1 + 2
    for im in images:
        arr = np.asarray(im.convert("RGB"))
        assert arr.size > 0 and arr.std() > 0  # not blank
    # the metrics table carries the numbers of the metrics files, rounded to 2 digits
    for name in RUNS:
        m = json.loads((fake_demo.recon / name / "metrics.json").read_text())["mesh"]
        row = re.search(rf'<tr data-run="{name}">(.*?)</tr>', text).group(1)
        cells = re.findall(r"<td>([^<]*)</td>", row)
        assert cells[1:4] == [f"{m['chamfer_mm'][k]:.2f}" for k in ("mean", "median", "rmse")]
        assert cells[4:7] == [f"{m['normal_deg'][k]:.2f}" for k in ("mean", "median", "rmse")]
        assert cells[7] == "1.0"  # wall time without the evaluation
    assert 'id="measurements"' in text and 'id="timings"' in text
    assert "sample s00001: scan_01, right foot, pitch 29 deg" in text
    assert "Not available" not in text


def test_vertex_errors_and_run_order(fake_demo):
    """Per-vertex errors are distances to the true surface; runs are listed pred first."""
    from foot.io.mesh_io import load_mesh
    from pipeline.report_figures import vertex_errors_mm
    from pipeline.report_sections import recon_entries

    gv, gf = load_mesh(fake_demo.scene / "mesh.obj")
    lifted = gv + [0.0, 0.0, 0.002]
    err = vertex_errors_mm(lifted, gv, gf)
    assert err.max() <= 2.0 + 1e-6 and np.median(err) > 0.5  # 2 mm up: 0 at the sides, 2 on top
    top = lifted[:, 2] > lifted[:, 2].max() - 1e-4
    assert np.allclose(err[top], 2.0, atol=0.05)
    assert [e["name"] for e in recon_entries(fake_demo.recon)] == ["sfm-pred", "o-oracle"]


def test_missing_sources_give_notes(tmp_path):
    layout = DemoLayout(tmp_path / "empty")
    build_report(layout, ReportSettings())
    text = layout.report.read_text()
    assert text.count("Not available") >= 4
    assert not _decoded_images(text)


@pytest.mark.skipif(chromium() is None, reason="chromium is not installed (apt-get install chromium)")
def test_report_in_headless_chromium(fake_demo):
    dom = dump_dom(fake_demo.report)
    n_img = len(re.findall(r"<img ", dom))
    assert n_img == len(_decoded_images(fake_demo.report.read_text()))
    decoded = re.findall(r'data-decoded="(\d+)x(\d+)"', dom)
    assert len(decoded) == n_img and all(int(w) > 0 and int(h) > 0 for w, h in decoded)
    assert f'data-images-decoded="{n_img}/{n_img}"' in dom
    assert re.search(r'<table id="metrics"', dom) and len(re.findall(r"<tr data-run=", dom)) == len(RUNS)
    png = screenshot(fake_demo.report, fake_demo.screenshot, window=(900, 1400))
    shot = np.asarray(Image.open(png).convert("RGB"))
    assert shot.shape == (1400, 900, 3)
    assert (shot < 250).any(axis=-1).mean() > 0.02  # something besides the white page

"""reconstruct: the whole FOCUS-SfM path on a small exact (ray-cast) scene, and the command."""
import json
import subprocess
import sys

import numpy as np
import pytest

from foot.io.exr import read_maps, write_maps
from reconstruct.config import MatchConfig, ReconConfig, SfmConfig
from reconstruct.run import point_metrics, reconstruct_scene
from reconstruct.sfm import mesh_from_points, oriented_points
from tests.helpers.synthetic import ellipsoid, label_views, ring_cameras, write_scene
from reconstruct.views import InputError

W, H, F = 240, 320, 280.0


@pytest.fixture(scope="module")
def ellipsoid_scene():
    v, f, toc = ellipsoid(subdivisions=5)
    cams = ring_cameras(8, f=F, width=W, height=H)
    return v, f, toc, cams, label_views(v, f, toc, cams)


def _cfg(**kw):
    # an ellipsoid touches the floor at one point: the sole completion (which assumes a foot
    # standing on it) would fill the floor under its bulge, so it is off for these scenes
    kw.setdefault("sole", False)
    return SfmConfig(match=MatchConfig(n_samples=1500, **kw.pop("match", {})), **kw)


def test_sfm_points_meet_loosened_targets(ellipsoid_scene):
    v, f, _, _, views = ellipsoid_scene
    pc = oriented_points(views, _cfg(), np.random.default_rng(0))
    m = point_metrics(pc.points, pc.normals, (v, f))
    assert m["n"] > 8000
    assert m["distance_mm"]["mean"] < 0.05, m
    assert m["normal_deg"]["mean"] < 3.0, m


def test_subpixel_and_aggregation_ablations_are_worse(ellipsoid_scene):
    v, f, _, _, views = ellipsoid_scene
    rng = lambda: np.random.default_rng(0)
    base = point_metrics(*_points(views, _cfg(), rng()), (v, f))
    none = point_metrics(*_points(views, _cfg(match={"subpixel": "none"}), rng()), (v, f))
    grid = point_metrics(*_points(views, _cfg(match={"subpixel": "grid"}), rng()), (v, f))
    assert base["distance_mm"]["mean"] < grid["distance_mm"]["mean"] < none["distance_mm"]["mean"]
    # per-pixel normal noise (about 5 deg): averaging the views' unit normals must help
    from dataclasses import replace
    noise = np.random.default_rng(5)
    noisy = []
    for view in views:
        n = view.normal + noise.normal(0, 0.06, view.normal.shape).astype(np.float32)
        n /= np.linalg.norm(n, axis=-1, keepdims=True)
        noisy.append(replace(view, normal=n))
    agg = point_metrics(*_points(noisy, _cfg(), rng()), (v, f))
    single = point_metrics(*_points(noisy, _cfg(aggregate_normals=False), rng()), (v, f))
    assert single["normal_deg"]["mean"] > 1.3 * agg["normal_deg"]["mean"], (single, agg)


def _points(views, cfg, rng):
    pc = oriented_points(views, cfg, rng)
    return pc.points, pc.normals


def test_sfm_mesh_is_close_to_the_surface(ellipsoid_scene):
    from foot.geometry.metrics import evaluate
    v, f, _, _, views = ellipsoid_scene
    cfg = _cfg(poisson_depth=7)
    pc = oriented_points(views, cfg, np.random.default_rng(0))
    mv, mf = mesh_from_points(pc.points, pc.normals, cfg)
    assert mv[:, 2].min() >= 0.0 and mv[:, 2].max() <= 0.15
    assert np.all(mv >= pc.points.min(0) - 0.001 - 1e-9)
    res = evaluate((mv, mf), (v, f), n=3000)
    assert res["pred_to_gt"]["chamfer_mm"]["mean"] < 0.5, res["pred_to_gt"]


def test_no_matches_is_a_clear_error(ellipsoid_scene):
    _, _, _, _, views = ellipsoid_scene
    from dataclasses import replace
    a, b = views[0], views[1]
    b = replace(b, toc=np.where(b.mask[..., None], 0.99, 0.0).astype(np.float32))
    a = replace(a, toc=np.where(a.mask[..., None], 0.01, 0.0).astype(np.float32))
    with pytest.raises(InputError, match="no TOC matches"):
        oriented_points([a, b], _cfg(), np.random.default_rng(0))


@pytest.fixture()
def small_scene(tmp_path, ellipsoid_scene):
    v, f, toc, cams, _ = ellipsoid_scene
    return write_scene(tmp_path / "scene", v, f, toc, cams[:5])


def test_command_writes_complete_recon_folder(small_scene):
    cfg = ReconConfig(sfm=_cfg(poisson_depth=6))
    out = reconstruct_scene(small_scene, "sfm", "oracle", 0, cfg)
    d = out["sfm"]
    for name in ("mesh.ply", "points.ply", "timing.json", "config.json", "metrics.json"):
        assert (d / name).is_file(), name
    timing = json.loads((d / "timing.json").read_text())
    assert timing["stages"]["sfm.match"]["wall_s"] > 0 and "cpu_s" in timing["stages"]["sfm.poisson"]
    cfg_saved = json.loads((d / "config.json").read_text())
    assert cfg_saved["config"]["sfm"]["poisson_depth"] == 6 and cfg_saved["inputs"] == "oracle"
    metrics = json.loads((d / "metrics.json").read_text())
    assert metrics["points"]["distance_mm"]["mean"] < 0.1
    assert not list((small_scene / "recon").glob(".*"))


def test_cli_views_option_and_help(small_scene):
    env_py = sys.executable
    r = subprocess.run([env_py, "-m", "reconstruct", f"scene={small_scene}", "method=sfm",
                        "views=3", "sfm.poisson_depth=6", "sfm.match.n_samples=500"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    saved = json.loads((small_scene / "recon/sfm/config.json").read_text())
    assert len(saved["views"]) == 3
    r = subprocess.run([env_py, "-m", "reconstruct", f"scene={small_scene / 'nope'}", "method=sfm"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "error:" in r.stderr and "nope" in r.stderr


def _fails(scene, match, exc=(InputError, ValueError, FileNotFoundError)):
    with pytest.raises(exc, match=match):
        reconstruct_scene(scene, "sfm", "oracle", 0, ReconConfig(sfm=_cfg(poisson_depth=6)))
    assert not (scene / "recon" / "sfm").exists()


def test_bad_inputs_fail_naming_the_view_and_leave_nothing(small_scene):
    cams_path = small_scene / "cameras.json"
    good = cams_path.read_text()
    exr = small_scene / "oracle" / "0002.exr"
    maps = read_maps(exr)
    # NaN on the foot
    bad = dict(maps)
    bad["toc"] = maps["toc"].copy()
    ii, jj = np.nonzero(maps["mask"] > 0.5)
    bad["toc"][ii[0], jj[0]] = np.nan
    write_maps(exr, bad, float_normals=True)
    _fails(small_scene, "'0002'.*NaN")
    # out-of-range TOC
    bad["toc"][ii[0], jj[0]] = 1.7
    write_maps(exr, bad, float_normals=True)
    _fails(small_scene, "'0002'.*out of range")
    # image size disagreeing with the camera
    write_maps(exr, {k: v[:100, :80] for k, v in maps.items()}, float_normals=True)
    _fails(small_scene, "0002")
    write_maps(exr, maps, float_normals=True)
    # malformed / missing cameras.json
    cams_path.write_text("{not json")
    _fails(small_scene, "cameras.json")
    cams_path.unlink()
    _fails(small_scene, "cameras.json")
    cams_path.write_text(good)
    # fewer than 2 usable views
    doc = json.loads(good)
    doc["views"] = doc["views"][:1]
    cams_path.write_text(json.dumps(doc))
    _fails(small_scene, "at least 2 views")
    cams_path.write_text(good)


def test_all_background_view_is_skipped_with_a_warning(small_scene):
    exr = small_scene / "oracle" / "0001.exr"
    maps = read_maps(exr)
    write_maps(exr, {k: np.zeros_like(v) for k, v in maps.items()}, float_normals=True)
    with pytest.warns(UserWarning, match="'0001'.*no foot pixels"):
        out = reconstruct_scene(small_scene, "sfm", "oracle", 0, ReconConfig(sfm=_cfg(poisson_depth=6)))
    saved = json.loads((out["sfm"] / "config.json").read_text())
    assert "0001" not in saved["views"] and len(saved["views"]) == 4


def test_eval_scores_every_method_folder(small_scene):
    from reconstruct.eval import EvalConfig, format_table, score_scene
    reconstruct_scene(small_scene, "sfm", "oracle", 0, ReconConfig(sfm=_cfg(poisson_depth=6)))
    scores = score_scene(EvalConfig(scene=str(small_scene), n=2000))
    assert list(scores) == ["sfm"]
    assert 0 < scores["sfm"]["mesh"]["pred_to_gt"]["chamfer_mm"]["mean"] < 1.0
    assert "sfm" in format_table(scores)
    with pytest.raises(FileNotFoundError, match="'o'"):
        score_scene(EvalConfig(scene=str(small_scene), methods=("o",)))


def test_pred_inputs_with_uncertainty_are_read(small_scene):
    from foot.scene.folder import Scene
    scene = Scene(small_scene)
    for name in scene.names():
        o = scene.oracle(name)
        std = np.where(o["mask"][..., None] > 0.5, 0.0005, 0.0).astype(np.float32) * np.ones(3, np.float32)
        scene.write_maps("pred", name, {
            "mask": np.clip(o["mask"] * 0.9 + 0.05, 0, 1), "toc": o["toc"], "toc_std": std,
            "normal": o["normal"], "normal_unc": np.full(o["mask"].shape, 3.0, np.float32)},
            float_normals=True)
    out = reconstruct_scene(small_scene, "sfm", "pred", 0, ReconConfig(sfm=_cfg(poisson_depth=6)))
    saved = json.loads((out["sfm"] / "config.json").read_text())
    assert saved["inputs"] == "pred" and len(saved["views"]) == 5
    assert json.loads((out["sfm"] / "metrics.json").read_text())["points"]["distance_mm"]["mean"] < 0.1

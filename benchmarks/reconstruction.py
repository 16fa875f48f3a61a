"""Accuracy and speed of FOCUS-SfM and FOCUS-O on exact synthetic scenes (the paper's tables).

Usage: python -m benchmarks.reconstruction [--foot find|procedural] [--seed N] [--quick]
       [--out DIR] [--skip sfm,o,adam,sole,noise,ablation,cli,views]

Scenes (``--foot``): ``procedural`` (default), an out-of-model foot that FIND did not generate
(the project's procedural foot, 44k vertices / 88k faces) whose TOC is baked the way a real
scan's is (FIND fitted to it, TOC transferred); or ``find``, a FIND foot with shape and pose
coefficients drawn within +-2 std, at subdivision level 3 (128k faces). Oracle labels are
ray-cast at 480x640 by foot.raster from ring cameras at 35 and 55 deg elevation.
Tables: (1) SfM points and mesh at 15 (and 30) views, chamfer overall, on the seen part only
and true surface -> mesh, seconds per stage; (2) FOCUS-O (LM default vs the paper's Adam
schedule) and the hybrid; (3) the sole completion on / off; (4) Gaussian TOC noise of std
0.005 declared as the prediction's uncertainty, with the ablations of its handling; (5)
heteroscedastic TOC and normal noise; (6) the whole ``python -m reconstruct`` command on a
scene folder (imports, reading, eval included); (7) the number-of-views study, also drawn as
OUT/reconstruct_views.png (Pillow).
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from foot.metrics import evaluate
from foot.model import default_model
from reconstruct.config import MatchConfig, OptimConfig, ReconConfig, SfmConfig
from reconstruct.optim import fit_model
from reconstruct.run import point_metrics, run_methods
from reconstruct.sfm import mesh_from_points, oriented_points, sole_completion
from reconstruct.timing import StageTimer
from reconstruct.views import View, spread_views
from tests.helpers.synthetic import add_noise, ring_cameras, write_scene

from ._views_plot import plot


def make_foot(model, foot: str, rng: np.random.Generator):
    """(verts, faces, per-vertex TOC, description) of the benchmark foot (see module doc)."""
    if foot == "find":
        c_s, c_p = rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3)
        v, f = model.posed(model.shape.latent(c_s), model.pose.latent(c_p),
                           [0.0, 0.0, rng.uniform(-0.5, 0.5)], level=3)
        v[:, 2] -= v[:, 2].min()
        return v, f, model.surface_toc(3), f"FIND foot (level 3), shape {np.round(c_s, 2).tolist()} std"
    from foot.fit import fit_to_surface
    from foot.scans import transfer
    from foot.shapegen import out_of_model_foot, sample_factors

    v, f = out_of_model_foot(sample_factors(rng, 1)[0], "right", voxel=0.001, faces=88000)
    fit = fit_to_surface(model, v, f, "right")
    return v, f, transfer(model, fit, v, 2)["toc"], "procedural (out-of-model) foot, TOC baked by a FIND fit"


def label_scene(foot, n_views: int):
    """The foot seen by ``n_views`` ring cameras, exact labels: (views, cameras, unseen (V,)
    bool over the gt vertices: on no face any camera sees)."""
    from foot.raster import render_labels

    v, f, toc = foot
    target = (float(v[:, 0].mean()), float(v[:, 1].mean()), 0.05)
    cams = ring_cameras(n_views, target=target, radius=0.45, elevations=(35.0, 55.0))
    views, seen = [], np.zeros(len(v), bool)
    for cam in cams:
        m = render_labels(v, f, toc, cam)
        views.append(View(camera=cam, mask=np.asarray(m["mask"]) > 0.5,
                          toc=np.asarray(m["toc"], np.float32), normal=np.asarray(m["normal"], np.float32)))
        seen[f[np.unique(m["face"][m["face"] >= 0])].ravel()] = True
    return views, cams, ~seen


def noisy_views(views, std: float, rng: np.random.Generator):
    """Views with Gaussian TOC noise of ``std`` (TOC units), declared as their toc_std."""
    out = []
    for v in views:
        toc = np.clip(v.toc + rng.normal(0, std, v.toc.shape), 0, 1) * v.mask[..., None]
        out.append(replace(v, toc=toc.astype(np.float32),
                           toc_std=np.where(v.mask[..., None], std, 0.0).repeat(3, -1).astype(np.float32)))
    return out


def run_sfm(views, gt, cfg: SfmConfig, seed: int, unseen=None, mesh: bool = True):
    t = StageTimer()
    pc = oriented_points(views, cfg, np.random.default_rng(seed), t)
    row = {"points": point_metrics(pc.points, pc.normals, gt), "timer": t, "pc": pc}
    if mesh:
        sole = sole_completion(views, pc, cfg, t)
        mesh_ = mesh_from_points(pc.points, pc.normals, cfg, (sole,), timer=t)
        row["mesh"] = evaluate(mesh_, gt)
        if unseen is not None:
            row["seen"] = evaluate(mesh_, gt, exclude=unseen)
    return row


def run_o(model, views, gt, pc, cfg: OptimConfig, seed: int):
    w0, c0 = time.perf_counter(), time.process_time()
    fit = fit_model(model, views, pc.tracks.toc, pc.points, cfg, np.random.default_rng(seed))
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    return {"fit": fit, "wall": wall, "cpu": cpu, "mesh": evaluate(fit.mesh(model), gt)}


def run_hybrid(model, views, gt, seed: int, cfg: ReconConfig = ReconConfig()):
    w0 = time.perf_counter()
    hyb = run_methods(views, ["sfm+o"], replace(cfg, seed=seed), model)["sfm+o"]
    return evaluate((hyb.verts, hyb.faces), gt), time.perf_counter() - w0


def table(title, head, rows):
    print(f"\n== {title}", flush=True)
    widths = [max(len(str(h)), *(len(str(r[i])) for r in rows)) for i, h in enumerate(head)]
    print("  ".join(str(h).rjust(w) for h, w in zip(head, widths)))
    for r in rows:
        print("  ".join(str(x).rjust(w) for x, w in zip(r, widths)), flush=True)


def f2(x):
    return f"{x:.2f}"


def f3(x):
    return f"{x:.3f}"


def mesh_cols(m):
    """Chamfer both ways, each way (mesh -> truth, truth -> mesh), normal error: means."""
    return [f3(m["chamfer_mm"]["mean"]), f3(m["pred_to_gt"]["chamfer_mm"]["mean"]),
            f3(m["gt_to_pred"]["chamfer_mm"]["mean"]), f2(m["normal_deg"]["mean"])]


def sfm_table(scenes, seed):
    rows = []
    for n, (gt, views, unseen) in scenes.items():
        r = run_sfm(views, gt, SfmConfig(), seed, unseen)
        st = r["timer"].stages
        wall = lambda *k: f2(sum(st[s]["wall_s"] for s in k))
        rows.append([n, r["points"]["n"], f3(r["points"]["distance_mm"]["mean"]),
                     f2(r["points"]["normal_deg"]["mean"]), *mesh_cols(r["mesh"]),
                     f3(r["seen"]["chamfer_mm"]["mean"]), wall("sfm.match"), wall("sfm.triangulate"),
                     wall("sfm.sole"), wall("sfm.poisson"), wall(*st)])
    table("FOCUS-SfM on oracle labels, 480x640 (targets: mesh chamfer <= 1.5 mm, normal <= 10 deg; "
          "wall seconds per stage)",
          ["views", "points", "pts mm", "pts deg", "chamfer mm", "mesh->gt mm", "gt->mesh mm", "normal deg",
           "seen-part mm", "match s", "triang s", "sole s", "poisson s", "total s"], rows)


def o_table(model, gt, views, seed, adam: bool):
    pc = oriented_points(views, SfmConfig(match=MatchConfig(n_samples=OptimConfig().init_samples)),
                         np.random.default_rng(seed))
    rows = []
    for name, cfg in [("lm (default)", OptimConfig())] + ([("adam 500+500", OptimConfig(solver="adam"))] if adam else []):
        r = run_o(model, views, gt, pc, cfg, seed)
        rows.append([name, f"{r['fit'].losses['all']:.3e}", *mesh_cols(r["mesh"]), f2(r["wall"]), f2(r["cpu"])])
    e, wall = run_hybrid(model, views, gt, seed)
    rows.append(["sfm+o (hybrid)", "-", *mesh_cols(e), f2(wall), "-"])
    table("FOCUS-O and the hybrid on oracle labels, 15 views (targets: FOCUS-O <= 5 s; "
          "sfm+o <= 1.0 mm on feet FIND did not generate)",
          ["method", "final loss", "chamfer mm", "mesh->gt mm", "gt->mesh mm", "normal deg", "wall s", "cpu s"], rows)


def sole_table(model, gt, views, unseen, seed):
    rows = []
    for name, sole in (("sfm, no sole completion", False), ("sfm + sole from the silhouettes", True)):
        r = run_sfm(views, gt, SfmConfig(sole=sole), seed, unseen)
        rows.append([name, *mesh_cols(r["mesh"]), f3(r["seen"]["chamfer_mm"]["mean"])])
    for name, sole in (("sfm+o, no sole completion", False), ("sfm+o (default)", True)):
        e, _ = run_hybrid(model, views, gt, seed, ReconConfig(sfm=SfmConfig(sole=sole)))
        rows.append([name, *mesh_cols(e), "-"])
    table("The unseen sole, 15 views, oracle labels", ["variant", "chamfer mm", "mesh->gt mm",
                                                       "gt->mesh mm", "normal deg", "seen-part mm"], rows)


def noise_table(model, gt, views, seed, std: float = 0.005):
    noisy = noisy_views(views, std, np.random.default_rng(seed + 7))
    m = MatchConfig()
    variants = [("default (smoothed by the declared std)", SfmConfig()),
                ("no smoothing", SfmConfig(match=replace(m, smooth_target=0.0))),
                ("no smoothing, exact-label tolerance 0.002", SfmConfig(match=replace(m, smooth_target=0.0, noisy_toc_dist=0.002))),
                ("smoothing, tolerance 0.002", SfmConfig(match=replace(m, noisy_toc_dist=0.002))),
                ("smoothing at most 1 px", SfmConfig(match=replace(m, smooth_max_px=1.0))),
                ("inverse-variance weighted triangulation", SfmConfig(weighted_triangulation=True)),
                ("the paper's mean reprojection filter", SfmConfig(reproj_stat="mean")),
                ("no reprojection filter", SfmConfig(max_reproj_px=1e9)),
                ("no outlier removal", SfmConfig(outlier_std=1e9))]
    rows = []
    for name, cfg in variants:
        r = run_sfm(noisy, gt, cfg, seed)
        rows.append([name, r["points"]["n"], f3(r["points"]["distance_mm"]["mean"]),
                     f3(r["points"]["distance_mm"]["median"]), *mesh_cols(r["mesh"])])
    e, _ = run_hybrid(model, noisy, gt, seed)
    rows.append(["sfm+o (hybrid)", "-", "-", "-", *mesh_cols(e)])
    table(f"TOC noise std {std} declared as toc_std, 15 views (targets: points <= 0.25 mm, "
          f"SfM mesh <= 2.0 mm)", ["variant", "points", "pts mean mm", "pts median mm",
                                   "chamfer mm", "mesh->gt mm", "gt->mesh mm", "normal deg"], rows)


def ablation_table(model, gt, views, seed):
    noisy = add_noise(views, np.random.default_rng(seed + 100))
    rows = []
    for name, cfg in [("sfm exact subpixel", SfmConfig()),
                      ("sfm grid x8 (paper)", SfmConfig(match=MatchConfig(subpixel="grid"))),
                      ("sfm no subpixel", SfmConfig(match=MatchConfig(subpixel="none"))),
                      ("sfm no normal aggregation", SfmConfig(aggregate_normals=False)),
                      ("sfm inverse-variance weighted triangulation", SfmConfig(weighted_triangulation=True)),
                      ("sfm paper's mean reprojection filter", SfmConfig(reproj_stat="mean")),
                      ("sfm poisson depth 8", SfmConfig(poisson_depth=8))]:
        r = run_sfm(noisy, gt, cfg, seed)
        rows.append([name, f3(r["points"]["distance_mm"]["mean"]), f2(r["points"]["normal_deg"]["mean"]),
                     *mesh_cols(r["mesh"])])
    pc = run_sfm(noisy, gt, SfmConfig(), seed, mesh=False)["pc"]
    for name, cfg in [("focus-o uncertainty", OptimConfig()), ("focus-o unweighted", OptimConfig(uncertainty=False))]:
        rows.append([name, "-", "-", *mesh_cols(run_o(model, noisy, gt, pc, cfg, seed)["mesh"])])
    table("Ablations with heteroscedastic noise, 15 views (TOC std 0.0005-0.004, normals ~4 deg)",
          ["variant", "pts mm", "pts deg", "chamfer mm", "mesh->gt mm", "gt->mesh mm", "normal deg"], rows)


def cli_table(foot, n_views: int = 15):
    """``python -m reconstruct`` as a user runs it, on a scene folder with mesh.obj."""
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        v, f, toc = foot
        target = (float(v[:, 0].mean()), float(v[:, 1].mean()), 0.05)
        scene = write_scene(Path(tmp) / "scene", v, f, toc,
                            ring_cameras(n_views, target=target, radius=0.45, elevations=(35.0, 55.0)))
        for method in ("sfm", "o", "sfm+o"):
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "reconstruct", f"scene={scene}", f"method={method}",
                            "inputs=oracle"], check=True, capture_output=True)
            wall = time.perf_counter() - t0
            timing = json.loads((scene / "recon" / method / "timing.json").read_text())
            metrics = json.loads((scene / "recon" / method / "metrics.json").read_text())
            st = timing["stages"]
            rows.append([method, f2(wall), f2(st["eval"]["wall_s"]), f2(st["load"]["wall_s"]),
                         f2(timing["total"]["wall_s"]), f3(metrics["mesh"]["chamfer_mm"]["mean"])])
    table(f"python -m reconstruct method=M inputs=oracle, {n_views} views, {len(f)}-face ground truth "
          f"(targets: sfm <= 4 s wall including imports and eval, eval <= 1.5 s)",
          ["method", "process wall s", "eval s", "load s", "stages s", "chamfer mm"], rows)


def views_study(model, foot, seed, out: Path, counts=(3, 5, 10, 15, 20, 30)):
    views30, cams, _ = label_scene(foot, max(counts))
    gt = foot[:2]
    rows, curves = [], {"sfm": [], "o": []}
    for n in counts:
        vs = [views30[i] for i in spread_views(cams, n)]
        r = run_sfm(vs, gt, SfmConfig(), seed)
        o = run_o(model, vs, gt, r["pc"], OptimConfig(), seed)
        curves["sfm"].append(r["mesh"]["chamfer_mm"]["mean"])
        curves["o"].append(o["mesh"]["chamfer_mm"]["mean"])
        rows.append([n, r["points"]["n"], f3(curves["sfm"][-1]), f3(curves["o"][-1]), f2(o["wall"])])
    table("Number of views (oracle): mesh chamfer mean (mm)", ["views", "sfm points", "sfm", "focus-o", "o fit s"], rows)
    out.mkdir(parents=True, exist_ok=True)
    print(f"plot: {plot(counts, curves, out / 'reconstruct_views.png')}")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0, help="scene and sampling seed")
    ap.add_argument("--quick", action="store_true", help="15-view tables only (no 30 views, no views study)")
    ap.add_argument("--skip", default="", help="comma list of parts to skip: sfm,o,adam,sole,noise,ablation,cli,views")
    ap.add_argument("--out", type=Path, default=Path("outputs/bench"), help="folder for the PNG plot")
    ap.add_argument("--foot", choices=["procedural", "find"], default="procedural",
                    help="an out-of-model procedural foot, or a FIND foot no scan uses")
    args = ap.parse_args(argv)
    skip = set(filter(None, args.skip.split(",")))
    model = default_model()
    v, f, toc, what = make_foot(model, args.foot, np.random.default_rng(args.seed))
    foot, gt = (v, f, toc), (v, f)
    views15, _, unseen = label_scene(foot, 15)
    print(f"scene: {what}, {len(f)} faces, 480x640, {int(np.mean([x.mask.sum() for x in views15]))} "
          f"foot pixels per view, {unseen.mean():.0%} of the surface unseen")
    scenes = {15: (gt, views15, unseen)}
    if not args.quick:
        views30, _, unseen30 = label_scene(foot, 30)
        scenes[30] = (gt, views30, unseen30)
    parts = [("sfm", lambda: sfm_table(scenes, args.seed)),
             ("o", lambda: o_table(model, gt, views15, args.seed, adam="adam" not in skip)),
             ("sole", lambda: sole_table(model, gt, views15, unseen, args.seed)),
             ("noise", lambda: noise_table(model, gt, views15, args.seed)),
             ("ablation", lambda: ablation_table(model, gt, views15, args.seed)),
             ("cli", lambda: cli_table(foot)),
             ("views", lambda: None if args.quick else views_study(model, foot, args.seed, args.out))]
    for name, run in parts:
        if name not in skip:
            run()


if __name__ == "__main__":
    main()

"""Accuracy and speed of FOCUS-SfM and FOCUS-O on exact synthetic scenes (the paper's tables).

Usage: python -m benchmarks.reconstruction [--seed N] [--quick] [--out DIR] [--skip adam,views]

Scenes (``--foot``): ``find``, a FIND foot (right, sole on the floor) with shape and pose
coefficients drawn within +-2 std, that no stand-in scan uses; or ``procedural``, an
out-of-model foot (the project's procedural foot, which FIND did not generate) whose TOC is
baked the way a real scan's is (FIND fitted to it, TOC transferred). Oracle labels are
ray-cast at 480x640 by foot.raster from cameras on two rings.
Tables: (1) SfM point cloud and mesh at 15 and 30 views with wall/CPU seconds per stage;
(2) FOCUS-O (LM default vs the paper's Adam schedule); (3) ablations with heteroscedastic TOC
noise (true std given as the prediction's uncertainty) and normal noise; (4) the
number-of-views study, also drawn as OUT/reconstruct_views.png (Pillow).
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from foot.atomic import atomic_path
from foot.metrics import evaluate
from foot.model import default_model
from reconstruct.config import MatchConfig, OptimConfig, ReconConfig, SfmConfig
from reconstruct.optim import fit_model
from reconstruct.run import point_metrics, run_methods
from reconstruct.sfm import mesh_from_points, oriented_points
from tests.helpers.synthetic import add_noise, label_views, ring_cameras
from reconstruct.timing import StageTimer
from reconstruct.views import spread_views


def make_foot(model, foot: str, rng: np.random.Generator):
    """(verts, faces, per-vertex TOC, description) of the benchmark foot (see module doc)."""
    if foot == "find":
        c_s, c_p = rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3)
        v, f = model.posed(model.shape.latent(c_s), model.pose.latent(c_p), [0.0, 0.0, rng.uniform(-0.5, 0.5)])
        v[:, 2] -= v[:, 2].min()
        return v, f, model.surface_toc(), f"FIND foot, shape {np.round(c_s, 2).tolist()} std"
    from foot.fit import fit_to_surface
    from foot.scans import transfer
    from foot.shapegen import out_of_model_foot, sample_factors

    v, f = out_of_model_foot(sample_factors(rng, 1)[0], "right", voxel=0.0015, faces=60000)
    fit = fit_to_surface(model, v, f, "right")
    return v, f, transfer(model, fit, v, 2)["toc"], "procedural (out-of-model) foot, TOC baked by a FIND fit"


def make_scene(model, n_views: int, rng: np.random.Generator, foot: str = "find"):
    """The benchmark foot seen by n_views ring cameras: (gt mesh, views, description)."""
    v, f, toc, what = make_foot(model, foot, rng)
    target = (float(v[:, 0].mean()), float(v[:, 1].mean()), 0.05)
    cams = ring_cameras(n_views, target=target, radius=0.45, elevations=(25.0, 50.0))
    return (v, f), label_views(v, f, toc, cams), what


def run_sfm(views, gt, cfg: SfmConfig, seed: int, mesh: bool = True):
    t = StageTimer()
    pc = oriented_points(views, cfg, np.random.default_rng(seed), t)
    row = {"points": point_metrics(pc.points, pc.normals, gt), "timer": t, "pc": pc}
    if mesh:
        v, f = mesh_from_points(pc.points, pc.normals, cfg, timer=t)
        row["mesh"] = evaluate((v, f), gt)
    return row


def run_o(model, views, gt, pc, cfg: OptimConfig, seed: int):
    w0, c0 = time.perf_counter(), time.process_time()
    fit = fit_model(model, views, pc.tracks.toc, pc.points, cfg, np.random.default_rng(seed))
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    v, f = fit.mesh(model)
    return {"fit": fit, "wall": wall, "cpu": cpu, "mesh": evaluate((v, f), gt),
            "vertex_mm": float(np.linalg.norm(v - gt[0], axis=1).mean() * 1e3) if v.shape == gt[0].shape
            else float("nan")}


def init_cloud(views, seed: int, n: int = 300):
    """The cheap triangulated matches FOCUS-O initialises from when run alone."""
    t0 = time.perf_counter()
    pc = oriented_points(views, SfmConfig(match=MatchConfig(n_samples=n)), np.random.default_rng(seed))
    return pc, time.perf_counter() - t0


def table(title, head, rows):
    print(f"\n== {title}")
    widths = [max(len(str(h)), *(len(str(r[i])) for r in rows)) for i, h in enumerate(head)]
    print("  ".join(str(h).rjust(w) for h, w in zip(head, widths)))
    for r in rows:
        print("  ".join(str(x).rjust(w) for x, w in zip(r, widths)))


def f3(x):
    return f"{x:.3f}"


def sfm_table(model, scenes, seed):
    rows = []
    for n, (gt, views, _) in scenes.items():
        r = run_sfm(views, gt, SfmConfig(), seed)
        st = r["timer"].stages
        pts = sum(st[k]["wall_s"] for k in st if k not in ("sfm.poisson", "sfm.crop"))
        pts_cpu = sum(st[k]["cpu_s"] for k in st if k not in ("sfm.poisson", "sfm.crop"))
        rows.append([n, r["points"]["n"], f3(r["points"]["distance_mm"]["mean"]),
                     f"{r['points']['normal_deg']['mean']:.2f}", f"{pts:.2f}", f"{pts_cpu:.2f}",
                     f"{st['sfm.match']['wall_s']:.2f}", f"{st['sfm.triangulate']['wall_s']:.2f}",
                     f"{st['sfm.poisson']['wall_s']:.2f}", f3(r["mesh"]["chamfer_mm"]["mean"]),
                     f"{r['mesh']['normal_deg']['mean']:.2f}"])
    table("FOCUS-SfM on oracle labels, 480x640 (targets: points <= 0.05 mm, normals <= 3 deg, "
          "points stage <= 2 s / 15 views, <= 4 s / 30 views)",
          ["views", "points", "dist mm", "normal deg", "pts wall s", "pts cpu s", "match s",
           "triang s", "poisson s", "chamfer mm", "mesh normal"], rows)


def o_table(model, gt, views, seed, adam: bool):
    pc, t_init = init_cloud(views, seed)
    rows = []
    for name, cfg in [("lm (default)", OptimConfig())] + ([("adam 500+500", OptimConfig(solver="adam"))] if adam else []):
        r = run_o(model, views, gt, pc, cfg, seed)
        rows.append([name, f"{r['fit'].losses['all']:.3e}", f"{r['vertex_mm']:.4f}",
                     f3(r["mesh"]["chamfer_mm"]["mean"]), f"{r['mesh']['normal_deg']['mean']:.2f}",
                     f"{r['wall'] + t_init:.2f}", f"{r['cpu']:.2f}"])
    w0, c0 = time.perf_counter(), time.process_time()
    hyb = run_methods(views, ["sfm+o"], ReconConfig(seed=seed), model)["sfm+o"]
    e = evaluate((hyb.verts, hyb.faces), gt)
    rows.append(["sfm+o (hybrid)", "-", "-", f3(e["chamfer_mm"]["mean"]), f"{e['normal_deg']['mean']:.2f}",
                 f"{time.perf_counter() - w0:.2f}", f"{time.process_time() - c0:.2f}"])
    table(f"FOCUS-O on oracle labels, 15 views (targets: chamfer <= 0.3 mm, normal <= 3 deg, <= 5 s; "
          f"sfm+o <= 0.5 mm; wall includes {t_init:.2f} s of init matching)",
          ["solver", "final loss", "vertex mm", "chamfer mm", "normal deg", "wall s", "cpu s"], rows)


def ablation_table(model, gt, views, seed):
    rng = np.random.default_rng(seed + 100)
    noisy = add_noise(views, rng)
    rows = []
    for label, vs in (("oracle", views), ("noisy", noisy)):
        for name, cfg in [("sfm exact subpixel", SfmConfig()),
                          ("sfm grid x8 (paper)", SfmConfig(match=MatchConfig(subpixel="grid"))),
                          ("sfm no subpixel", SfmConfig(match=MatchConfig(subpixel="none"))),
                          ("sfm no normal aggregation", SfmConfig(aggregate_normals=False)),
                          ("sfm poisson weight 0 (ref)", SfmConfig(poisson_point_weight=0.0)),
                          ("sfm poisson 1.5 samples/node", SfmConfig(poisson_samples_per_node=1.5)),
                          ("sfm + sole completion", SfmConfig(sole=True))]:
            r = run_sfm(vs, gt, cfg, seed)
            rows.append([label, name, f3(r["points"]["distance_mm"]["mean"]),
                         f"{r['points']['normal_deg']['mean']:.2f}", f3(r["mesh"]["chamfer_mm"]["mean"]),
                         f"{r['mesh']['normal_deg']['mean']:.2f}", f3(r["mesh"]["gt_to_pred"]["chamfer_mm"]["mean"])])
        pc = run_sfm(vs, gt, SfmConfig(), seed, mesh=False)["pc"]
        for name, cfg in [("focus-o uncertainty", OptimConfig()),
                          ("focus-o unweighted", OptimConfig(uncertainty=False))]:
            r = run_o(model, vs, gt, pc, cfg, seed)
            rows.append([label, name, "-", "-", f3(r["mesh"]["chamfer_mm"]["mean"]),
                         f"{r['mesh']['normal_deg']['mean']:.2f}", f3(r["mesh"]["gt_to_pred"]["chamfer_mm"]["mean"])])
        rows.append([label, "sfm+o hybrid", "-", "-", *hybrid_scores(model, vs, gt, pc, seed)])
    table("Ablations, 15 views (noisy: TOC std 0.0005-0.004 heteroscedastic, normals ~4 deg)",
          ["inputs", "variant", "pts mm", "pts deg", "chamfer mm", "normal deg", "gt->pred mm"], rows)


def hybrid_scores(model, views, gt, pc, seed):
    from reconstruct.run import Result, _hybrid
    from reconstruct.config import ReconConfig
    fit = fit_model(model, views, pc.tracks.toc, pc.points, OptimConfig(), np.random.default_rng(seed))
    v, f = fit.mesh(model)
    res = _hybrid(pc, Result(v, f), ReconConfig(), StageTimer(), np.random.default_rng(seed))
    m = evaluate((res.verts, res.faces), gt)
    return [f3(m["chamfer_mm"]["mean"]), f"{m['normal_deg']['mean']:.2f}", f3(m["gt_to_pred"]["chamfer_mm"]["mean"])]


def views_study(model, gt, views30, seed, out: Path, counts=(3, 5, 10, 15, 20, 30)):
    cams = [v.camera for v in views30]
    rows, curves = [], {"sfm": [], "o": []}
    for n in counts:
        vs = [views30[i] for i in spread_views(cams, n)]
        r = run_sfm(vs, gt, SfmConfig(), seed)
        o = run_o(model, vs, gt, r["pc"], OptimConfig(), seed)
        curves["sfm"].append(r["mesh"]["chamfer_mm"]["mean"])
        curves["o"].append(o["mesh"]["chamfer_mm"]["mean"])
        rows.append([n, r["points"]["n"], f3(curves["sfm"][-1]), f3(curves["o"][-1]), f"{o['wall']:.2f}"])
    table("Number of views (oracle): mesh chamfer mean (mm)", ["views", "sfm points", "sfm", "focus-o", "o fit s"], rows)
    out.mkdir(parents=True, exist_ok=True)
    path = plot(counts, curves, out / "reconstruct_views.png")
    print(f"plot: {path}")


def plot(xs, curves, path: Path, size=(640, 420)) -> Path:
    """Line plot of chamfer (mm, log scale) against views, written atomically with Pillow."""
    from PIL import Image, ImageDraw

    W, H = size
    L, R, T, B = 70, 20, 30, 50
    img = Image.new("RGB", size, "white")
    d = ImageDraw.Draw(img)
    ys = np.log10(np.maximum(np.concatenate([np.asarray(c) for c in curves.values()]), 1e-4))
    y0, y1 = np.floor(ys.min()), np.ceil(ys.max()) + (ys.max() == np.ceil(ys.max()))
    px = lambda x: L + (x - min(xs)) / (max(xs) - min(xs)) * (W - L - R)
    py = lambda y: H - B - (np.log10(max(y, 1e-4)) - y0) / (y1 - y0) * (H - T - B)
    d.rectangle([L, T, W - R, H - B], outline="black")
    for e in np.arange(y0, y1 + 1):
        yy = H - B - (e - y0) / (y1 - y0) * (H - T - B)
        d.line([L, yy, W - R, yy], fill=(220, 220, 220))
        d.text((5, yy - 6), f"{10 ** e:g} mm", fill="black")
    for x in xs:
        d.text((px(x) - 6, H - B + 8), str(x), fill="black")
    d.text((W // 2 - 40, H - 20), "number of views", fill="black")
    d.text((L, 8), "chamfer mean (mm) vs views, oracle labels", fill="black")
    for (name, c), col in zip(curves.items(), [(200, 40, 40), (40, 80, 200)]):
        name = {"sfm": "FOCUS-SfM", "o": "FOCUS-O"}.get(name, name)
        pts = [(px(x), py(y)) for x, y in zip(xs, c)]
        d.line(pts, fill=col, width=3)
        for p in pts:
            d.ellipse([p[0] - 3, p[1] - 3, p[0] + 3, p[1] + 3], fill=col)
        d.text((pts[-1][0] - 60, pts[-1][1] - 16), name, fill=col)
    with atomic_path(path, ".png") as tmp:
        img.save(tmp, format="PNG")
    return path


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0, help="scene and sampling seed")
    ap.add_argument("--quick", action="store_true", help="15-view tables only (no 30 views, no views study)")
    ap.add_argument("--skip", default="", help="comma list of parts to skip: sfm,o,adam,ablation,views")
    ap.add_argument("--out", type=Path, default=Path("outputs/bench"), help="folder for the PNG plot")
    ap.add_argument("--foot", choices=["find", "procedural"], default="find",
                    help="a FIND foot no scan uses, or an out-of-model procedural foot")
    args = ap.parse_args(argv)
    skip = set(filter(None, args.skip.split(",")))
    model = default_model()
    gt, views30, what = make_scene(model, 30, np.random.default_rng(args.seed), args.foot)
    cams = [v.camera for v in views30]
    views15 = [views30[i] for i in spread_views(cams, 15)]
    print(f"scene: {what}, {len(gt[1])} faces, 480x640, "
          f"{int(np.mean([v.mask.sum() for v in views15]))} foot pixels per view")
    scenes = {15: (gt, views15, None)} if args.quick else {15: (gt, views15, None), 30: (gt, views30, None)}
    if "sfm" not in skip:
        sfm_table(model, scenes, args.seed)
    if "o" not in skip:
        o_table(model, gt, views15, args.seed, adam="adam" not in skip)
    if "ablation" not in skip:
        ablation_table(model, gt, views15, args.seed)
    if not args.quick and "views" not in skip:
        views_study(model, gt, views30, args.seed, args.out)


if __name__ == "__main__":
    main()

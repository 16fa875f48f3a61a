"""Accuracy and speed of FOCUS-SfM and FOCUS-O on exact synthetic scenes (the paper's tables).

Usage: python -m benchmarks.reconstruction [foot=find|procedural|arched] [seed=0] [quick=true]
       [out=DIR] [skip=sfm,o,adam,sole,noise,ablation,cli,views]

Scenes (``foot=``): ``procedural`` (default), an out-of-model foot that FIND did not generate
(the project's procedural foot, 44k vertices / 88k faces) whose TOC is baked the way a real
scan's is (FIND fitted to it, TOC transferred); ``arched``, the same foot with its medial arch
raised 20 mm (foot.standins.shapegen.raise_arch: a high arch FIND's shape space does not reach); or
``find``, a FIND foot with shape and pose
coefficients drawn within +-2 std, at subdivision level 3 (128k faces). Oracle labels are
ray-cast at 480x640 by foot.geometry.raster from ring cameras at 35 and 55 deg elevation.
Tables: (1) SfM points and mesh at 15 (and 30) views, chamfer overall, on the seen part, on
the unseen sole (the true surface no camera sees) and true surface -> mesh, the measured arch
height against the true mesh's, seconds per stage; (2) FOCUS-O (LM default vs the paper's Adam
schedule) and the hybrid, split the same way; (3) the sole completions (none, flat, from the
FIND fit) for SfM and the hybrid; (4) Gaussian TOC noise of std
0.005 declared as the prediction's uncertainty, with the ablations of its handling; (5)
heteroscedastic TOC and normal noise; (6) the whole ``python -m reconstruct`` command on a
scene folder (imports, reading, eval included); (7) the number-of-views study, also drawn as
OUT/reconstruct_views.png (Pillow).
"""
from __future__ import annotations

import json
import resource
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from foot.config import from_cli
from foot.errors import cli_errors
from foot.geometry.metrics import evaluate
from foot.model.numpy_model import default_model
from reconstruct.config import MatchConfig, OptimConfig, ReconConfig, SfmConfig
from reconstruct.measure import measure
from reconstruct.optim import fit_model
from reconstruct.run import point_metrics, run_methods
from reconstruct.sfm import oriented_points
from reconstruct.timing import StageTimer
from reconstruct.views import spread_views
from tests.helpers.synthetic import add_noise, ring_cameras, write_scene

from ._views_plot import plot
from .recon_feet import label_scene, make_foot, noisy_views


def run_sfm(views, gt, cfg: SfmConfig, seed: int, unseen=None, mesh: bool = True, model=None):
    """FOCUS-SfM as ``run_methods`` runs it (with ``model``, sole='find' runs the fit too;
    without, the sole is flat); ``mesh=False``: the point cloud only."""
    if not mesh:
        t = StageTimer()
        pc = oriented_points(views, cfg, np.random.default_rng(seed), t)
        return {"points": point_metrics(pc.points, pc.normals, gt), "timer": t, "pc": pc}
    w0, c0 = time.perf_counter(), time.process_time()
    res = run_methods(views, ["sfm"], ReconConfig(sfm=cfg, seed=seed), model)["sfm"]
    row = {"points": point_metrics(res.points, res.normals, gt), "timer": res.timer,
           "mesh": evaluate((res.verts, res.faces), gt), "res": res,
           "wall": time.perf_counter() - w0, "cpu": time.process_time() - c0}
    if unseen is not None:
        row["seen"] = evaluate((res.verts, res.faces), gt, exclude=unseen)
    return row


def sole_cols(mesh, gt, unseen, true_arch: float):
    """Chamfer mean on the seen part and on the unseen sole (mm), measured arch height and
    its error against the true mesh's (mm)."""
    seen = evaluate(mesh, gt, exclude=unseen)["chamfer_mm"]["mean"]
    sole = evaluate(mesh, gt, exclude=~unseen)["chamfer_mm"]["mean"]
    try:
        arch = measure(*mesh).arch_height_mm
    except ValueError:
        arch = float("nan")
    return [f3(seen), f3(sole), f2(arch), f2(arch - true_arch)]


def run_o(model, views, gt, pc, cfg: OptimConfig, seed: int):
    w0, c0 = time.perf_counter(), time.process_time()
    fit = fit_model(model, views, pc.tracks.toc, pc.points, cfg, np.random.default_rng(seed))
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    return {"fit": fit, "wall": wall, "cpu": cpu, "mesh": evaluate(fit.mesh(model), gt)}


def run_hybrid(model, views, gt, seed: int, cfg: ReconConfig = ReconConfig()):
    w0 = time.perf_counter()
    hyb = run_methods(views, ["sfm+o"], replace(cfg, seed=seed), model)["sfm+o"]
    return evaluate((hyb.verts, hyb.faces), gt), time.perf_counter() - w0, (hyb.verts, hyb.faces)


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


def sfm_table(model, scenes, seed, true_arch):
    rows = []
    for n, (gt, views, unseen) in scenes.items():
        r = run_sfm(views, gt, SfmConfig(), seed, unseen, model=model)
        st = r["timer"].stages
        wall = lambda *k: f2(sum(st[s]["wall_s"] for s in k if s in st))
        mesh = (r["res"].verts, r["res"].faces)
        rows.append([n, r["points"]["n"], f3(r["points"]["distance_mm"]["mean"]),
                     f2(r["points"]["normal_deg"]["mean"]), *mesh_cols(r["mesh"]),
                     *sole_cols(mesh, gt, unseen, true_arch), wall("sfm.match"), wall("o.fit"),
                     wall("sfm.sole"), wall("sfm.poisson"), f2(r["wall"]), f2(r["cpu"])])
    table(f"FOCUS-SfM on oracle labels, 480x640, sole from the FIND fit (targets: mesh chamfer <= 1.5 mm, "
          f"normal <= 10 deg; arched foot <= 1.0 mm, unseen sole <= 2.0 mm, arch height within 2 mm of "
          f"the true {true_arch:.1f} mm; wall seconds per stage, CPU seconds in all)",
          ["views", "points", "pts mm", "pts deg", "chamfer mm", "mesh->gt mm", "gt->mesh mm", "normal deg",
           "seen-part mm", "unseen-sole mm", "arch mm", "arch err mm", "match s", "fit s", "sole s",
           "poisson s", "wall s", "cpu s"], rows)


def o_table(model, gt, views, unseen, seed, adam: bool, true_arch: float):
    pc = oriented_points(views, SfmConfig(match=MatchConfig(n_samples=OptimConfig().init_samples)),
                         np.random.default_rng(seed))
    rows = []
    for name, cfg in [("lm (default)", OptimConfig())] + ([("adam 500+500", OptimConfig(solver="adam"))] if adam else []):
        r = run_o(model, views, gt, pc, cfg, seed)
        rows.append([name, f"{r['fit'].losses['all']:.3e}", *mesh_cols(r["mesh"]),
                     *sole_cols(r["fit"].mesh(model), gt, unseen, true_arch), f2(r["wall"]), f2(r["cpu"])])
    e, wall, mesh = run_hybrid(model, views, gt, seed)
    rows.append(["sfm+o (hybrid)", "-", *mesh_cols(e), *sole_cols(mesh, gt, unseen, true_arch), f2(wall), "-"])
    table("FOCUS-O and the hybrid on oracle labels, 15 views (targets: FOCUS-O <= 5 s; "
          "sfm+o <= 1.0 mm on feet FIND did not generate)",
          ["method", "final loss", "chamfer mm", "mesh->gt mm", "gt->mesh mm", "normal deg", "seen-part mm",
           "unseen-sole mm", "arch mm", "arch err mm", "wall s", "cpu s"], rows)


def sole_table(model, gt, views, unseen, seed, true_arch: float):
    rows = []
    for name, sole in (("sfm, no sole completion", "none"), ("sfm + flat sole from the silhouettes", "flat"),
                       ("sfm + sole from the FIND fit (default)", "find")):
        r = run_sfm(views, gt, SfmConfig(sole=sole), seed, unseen, model=model)
        mesh = (r["res"].verts, r["res"].faces)
        rows.append([name, *mesh_cols(r["mesh"]), *sole_cols(mesh, gt, unseen, true_arch), f2(r["cpu"])])
    for name, sole in (("sfm+o, no sole completion", "none"), ("sfm+o, flat sole", "flat"),
                       ("sfm+o, sole from the FIND fit (default)", "find")):
        e, _, mesh = run_hybrid(model, views, gt, seed, ReconConfig(sfm=SfmConfig(sole=sole)))
        rows.append([name, *mesh_cols(e), *sole_cols(mesh, gt, unseen, true_arch), "-"])
    table(f"The unseen sole, 15 views, oracle labels (true arch height {true_arch:.1f} mm)",
          ["variant", "chamfer mm", "mesh->gt mm", "gt->mesh mm", "normal deg", "seen-part mm",
           "unseen-sole mm", "arch mm", "arch err mm", "cpu s"], rows)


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
    e, _, _ = run_hybrid(model, noisy, gt, seed)
    rows.append(["sfm+o (hybrid)", "-", "-", "-", *mesh_cols(e)])
    table(f"TOC noise std {std} declared as toc_std, 15 views, SfM variants with the flat sole (no fit) "
          f"(targets: points <= 0.25 mm, SfM mesh <= 2.0 mm)", ["variant", "points", "pts mean mm", "pts median mm",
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
    table("Ablations with heteroscedastic noise, 15 views (TOC std 0.0005-0.004, normals ~4 deg), flat sole",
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
            t0, c0 = time.perf_counter(), _child_cpu()
            subprocess.run([sys.executable, "-m", "reconstruct", f"scene={scene}", f"method={method}",
                            "inputs=oracle"], check=True, capture_output=True)
            wall, cpu = time.perf_counter() - t0, _child_cpu() - c0
            timing = json.loads((scene / "recon" / method / "timing.json").read_text())
            metrics = json.loads((scene / "recon" / method / "metrics.json").read_text())
            st = timing["stages"]
            fit = st.get("o.fit", {}).get("cpu_s")
            rows.append([method, f2(wall), f2(cpu), "-" if fit is None else f2(fit), f2(st["eval"]["wall_s"]),
                         f2(st["load"]["wall_s"]), f2(timing["total"]["wall_s"]),
                         f3(metrics["mesh"]["chamfer_mm"]["mean"])])
    table(f"python -m reconstruct method=M inputs=oracle, {n_views} views, {len(f)}-face ground truth "
          f"(targets: sfm <= 4 s wall including imports and eval, eval <= 1.5 s)",
          ["method", "process wall s", "process cpu s", "fit cpu s", "eval s", "load s", "stages s",
           "chamfer mm"], rows)


def _child_cpu() -> float:
    """CPU seconds (user + system) of this process's finished children so far."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def views_study(model, foot, seed, out: Path, counts=(3, 5, 10, 15, 20, 30)):
    views30, cams, _ = label_scene(foot, max(counts))
    gt = foot[:2]
    rows, curves = [], {"sfm": [], "o": []}
    for n in counts:
        vs = [views30[i] for i in spread_views(cams, n)]
        r = run_sfm(vs, gt, SfmConfig(), seed, model=model)
        pc = oriented_points(vs, SfmConfig(), np.random.default_rng(seed))
        o = run_o(model, vs, gt, pc, OptimConfig(), seed)
        curves["sfm"].append(r["mesh"]["chamfer_mm"]["mean"])
        curves["o"].append(o["mesh"]["chamfer_mm"]["mean"])
        rows.append([n, r["points"]["n"], f3(curves["sfm"][-1]), f3(curves["o"][-1]), f2(o["wall"])])
    table("Number of views (oracle): mesh chamfer mean (mm)", ["views", "sfm points", "sfm", "focus-o", "o fit s"], rows)
    out.mkdir(parents=True, exist_ok=True)
    print(f"plot: {plot(counts, curves, out / 'reconstruct_views.png')}")


PARTS = ("sfm", "o", "adam", "sole", "noise", "ablation", "cli", "views")


@dataclass(frozen=True)
class ReconBenchArgs:
    """The benchmark's arguments."""

    seed: int = 0
    """Scene and sampling seed."""
    quick: bool = False
    """15-view tables only (no 30 views, no views study)."""
    skip: str = ""
    """Comma list of parts to skip: sfm, o, adam, sole, noise, ablation, cli, views."""
    out: str = "outputs/bench"
    """Folder of the views study's PNG plot (reconstruct_views.png)."""
    foot: str = "procedural"
    """The scene's foot: procedural (out-of-model), arched (the same with a raised arch) or
    find (a FIND foot no scan uses)."""

    def validate(self) -> None:
        if self.foot not in ("procedural", "arched", "find"):
            raise ValueError(f"foot must be procedural, arched or find, got {self.foot!r}")
        unknown = set(filter(None, self.skip.split(","))) - set(PARTS)
        if unknown:
            raise ValueError(f"skip: unknown parts {sorted(unknown)} (parts: {','.join(PARTS)})")


def main(argv=None) -> None:
    with cli_errors():
        args = from_cli(ReconBenchArgs, sys.argv[1:] if argv is None else argv, __doc__)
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
    true_arch = measure(v, f).arch_height_mm
    parts = [("sfm", lambda: sfm_table(model, scenes, args.seed, true_arch)),
             ("o", lambda: o_table(model, gt, views15, unseen, args.seed, "adam" not in skip, true_arch)),
             ("sole", lambda: sole_table(model, gt, views15, unseen, args.seed, true_arch)),
             ("noise", lambda: noise_table(model, gt, views15, args.seed)),
             ("ablation", lambda: ablation_table(model, gt, views15, args.seed)),
             ("cli", lambda: cli_table(foot)),
             ("views", lambda: None if args.quick else views_study(model, foot, args.seed, Path(args.out)))]
    for name, run in parts:
        if name not in skip:
            run()


if __name__ == "__main__":
    main()

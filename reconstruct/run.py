"""Reconstruction runs: scene folder -> views -> FOCUS-SfM / FOCUS-O / hybrid -> recon/METHOD/.

Pure steps (:func:`load_views`, :func:`run_methods`) and one writer (:func:`write_result`),
used by ``python -m reconstruct`` and the benchmarks.
"""
from __future__ import annotations

import json
import sys
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree
from tqdm import tqdm

from foot.io import mesh_io
from foot.geometry.mesh import face_areas, face_normals, sample_surface, vertex_normals
from foot.geometry.metrics import evaluate
from foot.geometry.toc import closest_point
from foot.io.atomic import check_writable
from foot.model.numpy_model import default_model, load_model
from foot.scene.folder import Scene, recon_writers, scene_model_digest

from .config import ReconConfig, to_dict
from .optim import fit_model, region_faces
from .sfm import PointCloud, mesh_from_points, oriented_points, sole_completion
from .sole_model import ModelSurface
from .timing import StageTimer
from .views import InputError, View, spread_views, usable_views, view_from_maps

METHODS = ("sfm", "o", "sfm+o")


@dataclass
class Result:
    """One method's output: mesh (verts (V, 3), faces (F, 3)) in metres, world frame; the
    oriented points (SfM), model parameters (FOCUS-O) and the stage timer."""

    verts: np.ndarray
    faces: np.ndarray
    points: np.ndarray | None = None
    normals: np.ndarray | None = None
    params: dict | None = None
    timer: StageTimer = field(default_factory=StageTimer)
    counts: dict = field(default_factory=dict)
    regions: dict | None = None


def parse_methods(method: str) -> list[str]:
    """'sfm' | 'o' | 'sfm+o' | 'all' (all three) | comma-separated list -> method names."""
    names = list(METHODS) if method == "all" else [m.strip() for m in str(method).split(",")]
    bad = [m for m in names if m not in METHODS]
    if bad or not names:
        raise InputError(f"unknown method {bad or method!r}: use one of {list(METHODS)} or 'all'")
    return names


def load_views(scene: Scene, inputs: str, n_views: int = 0, mask_threshold: float = 0.5,
               min_views: int = 2) -> list[View]:
    """Validated views of ``scene`` from its ``oracle/`` or ``pred/`` maps.

    ``n_views`` > 0 keeps that many cameras spread evenly in azimuth. All-background views
    are skipped with a warning; any other bad view raises :class:`InputError` naming it.
    """
    if inputs not in ("pred", "oracle"):
        raise InputError(f"inputs must be 'pred' or 'oracle', got {inputs!r}")
    try:
        cams = scene.cameras()
    except (ValueError, KeyError) as e:
        raise InputError(str(e)) from e
    if n_views > len(cams):
        raise InputError(f"views={n_views}, but {scene.folder} has {len(cams)} cameras (views=0 uses all)")
    if n_views:
        cams = [cams[i] for i in spread_views(cams, int(n_views))]
    if inputs == "pred":
        check_pred_files(scene, [c.name for c in cams])
    views = []
    for cam in cams:
        if not scene.has(inputs, cam.name):
            raise InputError(f"{scene.folder}: view {cam.name!r} has no {inputs}/{cam.name}.exr")
        try:
            maps = scene.pred(cam.name) if inputs == "pred" else scene.oracle(cam.name)
        except ValueError as e:
            raise InputError(f"view {cam.name!r}: {e}") from e
        views.append(view_from_maps(cam, maps, mask_threshold, source=f"{inputs}/{cam.name}.exr"))
    return usable_views(views, min_views)


def _sfm(views, pc: PointCloud, cfg: ReconConfig, timer, surface, rng, mesh: bool = True):
    """The SfM point cloud's sole completion (shared with the hybrid; from the fitted model's
    ``surface`` (:class:`reconstruct.sole_model.ModelSurface`, or None) when
    ``sfm.sole='find'``) and, with ``mesh``, the FOCUS-SfM result: ``(sole (points, normals),
    Result or None)``."""
    sole = sole_completion(views, pc, cfg.sfm, timer, surface, rng)
    used = "flat (no model)" if cfg.sfm.sole == "find" and surface is None else cfg.sfm.sole
    if not mesh:
        return sole, None
    v, f = mesh_from_points(pc.points, pc.normals, cfg.sfm, (sole,), timer)
    return sole, Result(v, f, pc.points, pc.normals, timer=timer,
                        counts={**pc.counts, "sole_points": len(sole[0]), "sole": used})


def _focus_o(views, cfg: ReconConfig, model, rng, timer, pc: PointCloud | None):
    if pc is None:
        init = replace(cfg.sfm, match=replace(cfg.sfm.match, n_samples=cfg.optim.init_samples))
        with timer("o.init_matches"):
            pc = oriented_points(views, init, rng)
    with timer("o.fit"):
        fit = fit_model(model, views, pc.tracks.toc, pc.points, cfg.optim, rng)
        v, f = fit.mesh(model)
    return fit, Result(np.asarray(v), np.asarray(f), params=fit.to_dict(), timer=timer,
                       regions=region_faces(model))


def _hybrid(pc: PointCloud, sole, o: Result, cfg: ReconConfig, timer, rng) -> Result:
    """SfM points, plus the model's surface where the data leave a gap and the model agrees
    with the data around it, plus the sole completion where it does not.

    The model is trusted at a place when the 16 SfM points nearest to it lie within
    ``fill_misfit`` plus three times the cloud's roughness (:func:`roughness`: noisy points
    cannot show a misfit smaller than their own scatter) of the model surface (median).
    Trusted model samples with no SfM point within ``fill_radius`` fill in; sole-completion points join only where the model is not
    trusted (an out-of-model foot, whose fitted surface would fold against the SfM points).
    ``sole``: the sole completion's (points, normals) of :func:`_sfm`.
    """
    c = cfg.sfm
    with timer("hybrid.fill"):
        n = int(face_areas(o.verts, o.faces).sum() / c.fill_spacing ** 2)
        pts, fidx = sample_surface(o.verts, o.faces, n, rng)
        nrm = face_normals(o.verts, o.faces)[fidx]
        tree = cKDTree(pc.points)
        misfit = closest_point(o.verts, o.faces, pc.points)[1]
        bound = c.fill_misfit + 3.0 * roughness(pc.points, tree)
        k = min(16, len(pc.points))
        trusted = lambda p: np.median(misfit[tree.query(p, k=k)[1]].reshape(len(p), k), axis=1) <= bound
        fill = (tree.query(pts)[0] > c.fill_radius) & trusted(pts)
    if len(sole[0]):
        keep = ~trusted(sole[0])
        sole = (sole[0][keep], sole[1][keep])
    v, f = mesh_from_points(pc.points, pc.normals, c, ((pts[fill], nrm[fill]), sole), timer)
    return Result(v, f, pc.points, pc.normals, params=o.params, timer=timer,
                  counts={**pc.counts, "fill_points": int(fill.sum()), "sole_points": len(sole[0])})


def roughness(points: np.ndarray, tree: cKDTree | None = None, k: int = 16) -> float:
    """Median scatter (metres) of oriented points about their local plane: the std along the
    smallest principal axis of each point's ``k`` neighbours (exact points: microns)."""
    tree = tree or cKDTree(points)
    nb = points[tree.query(points, k=min(k, len(points)))[1]]
    nb = nb - nb.mean(1, keepdims=True)
    cov = np.einsum("nki,nkj->nij", nb, nb) / nb.shape[1]
    return float(np.median(np.sqrt(np.maximum(np.linalg.eigvalsh(cov)[:, 0], 0.0))))


def run_methods(views: list[View], methods: list[str], cfg: ReconConfig, model=None,
                rng: np.random.Generator | None = None) -> dict[str, Result]:
    """Run the requested methods, sharing the SfM point cloud and the model fit (which
    FOCUS-SfM needs too for ``sfm.sole='find'``; without a ``model`` it completes the sole
    flat)."""
    rng = rng or np.random.default_rng(cfg.seed)
    want_sfm = "sfm" in methods or "sfm+o" in methods
    if ("o" in methods or "sfm+o" in methods) and model is None:
        raise ValueError("FOCUS-O needs the foot model")
    want_fit = model is not None and ("o" in methods or "sfm+o" in methods or cfg.sfm.sole == "find")
    out: dict[str, Result] = {}
    timer = StageTimer()
    pc = oriented_points(views, cfg.sfm, rng, timer) if want_sfm else None
    too_few = want_sfm and len(pc.points) < cfg.sfm.min_points
    if too_few:
        methods, want_sfm = _without_sfm(methods, len(pc.points), len(views), cfg.sfm.min_points), False
    only_sole = not ("o" in methods or "sfm+o" in methods)  # the fit serves the sole alone
    fcfg = replace(cfg, optim=replace(cfg.optim, n_samples=cfg.sfm.sole_fit_samples)) if only_sole else cfg
    o = _focus_o(views, fcfg, model, rng, StageTimer(), pc)[1] if want_fit else None
    if o is not None and want_sfm and cfg.sfm.sole == "find":  # the fit is part of this SfM run
        timer.stages.update({k: dict(v) for k, v in o.timer.stages.items()})
    if want_sfm:
        surface = None
        if o is not None and cfg.sfm.sole == "find":
            surface = ModelSurface.of_fit(model, o.verts, o.faces)
        sole, res = _sfm(views, pc, cfg, timer, surface, rng, mesh="sfm" in methods)
        if res is not None:
            out["sfm"] = res
    if "o" in methods:
        out["o"] = o
    if "sfm+o" in methods and too_few:  # FOCUS-O's mesh
        out["sfm+o"] = replace(o, counts={**o.counts, "points": len(pc.points), "sfm_left_out": 1})
    elif "sfm+o" in methods:
        htimer = StageTimer()  # the shared point cloud and fit count towards the hybrid
        htimer.stages.update({k: dict(v) for k, v in timer.stages.items()
                              if k not in ("sfm.poisson", "sfm.crop")})
        htimer.stages.update({k: dict(v) for k, v in o.timer.stages.items()})
        out["sfm+o"] = _hybrid(pc, sole, o, cfg, htimer, rng)
    return out


def _without_sfm(methods: list[str], n: int, n_views: int, need: int) -> list[str]:
    """``methods`` less FOCUS-SfM after only ``n`` oriented points (warned); InputError when
    nothing else was asked for."""
    why = (f"only {n} oriented points agree between the {n_views} views (sfm.min_points={need}): "
           f"their cameras or predictions disagree")
    if not any(m in methods for m in ("o", "sfm+o")):
        raise InputError(f"{why}; FOCUS-O (method=o) needs no points")
    warnings.warn(f"{why}: FOCUS-SfM is left out and the hybrid is FOCUS-O's mesh", stacklevel=2)
    return [m for m in methods if m != "sfm"]


def point_metrics(points: np.ndarray, normals: np.ndarray, gt) -> dict:
    """Oriented point cloud against the ground-truth mesh: distance to the surface (mm) and
    normal angle to the closest triangle's normal (deg), mean / median / RMSE."""
    gv, gf = gt
    _, d, fi = closest_point(gv, gf, points)
    cos = np.clip((face_normals(gv, gf)[fi] * normals).sum(1), -1.0, 1.0)
    ang = np.degrees(np.arccos(cos))
    stat = lambda x: {"mean": float(x.mean()), "median": float(np.median(x)),
                      "rmse": float(np.sqrt(np.mean(x ** 2)))}
    return {"distance_mm": stat(d * 1e3), "normal_deg": stat(ang), "n": int(len(points))}


def write_result(tmp: Path, method: str, res: Result, run_info: dict, gt=None) -> None:
    """Write one result folder ``tmp`` (a staging ``recon/.METHOD.tmp``): mesh.ply, points.ply
    (SfM), params.json and regions.json (FOCUS-O: sole / ankle-cap face indices), timing.json,
    config.json and, with ``gt`` (verts, faces), metrics.json."""
    mesh_io.save_mesh(tmp / "mesh.ply", res.verts, res.faces,
                      normals=vertex_normals(res.verts, res.faces))
    if res.points is not None:
        mesh_io.save_points_ply(tmp / "points.ply", res.points, res.normals)
    if res.params is not None:
        _dump(tmp / "params.json", res.params)
    if res.regions is not None:
        _dump(tmp / "regions.json", res.regions)
    _dump(tmp / "config.json", {**run_info, "method": method})
    if gt is not None:
        with res.timer("eval"):
            metrics = {"mesh": evaluate((res.verts, res.faces), gt)}
            if res.points is not None:
                metrics["points"] = point_metrics(res.points, res.normals, gt)
        _dump(tmp / "metrics.json", metrics)
    _dump(tmp / "timing.json", {**res.timer.as_dict(), "counts": res.counts})


def _dump(path: Path, obj) -> None:
    path.write_text(json.dumps(obj, indent=1, default=_jsonable))


def _jsonable(x):
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    raise TypeError(f"not JSON-serialisable: {type(x)}")


def reconstruct_scene(folder, method: str = "all", inputs: str = "oracle", n_views: int = 0,
                      cfg: ReconConfig = ReconConfig(), model_loader=None) -> dict[str, Path]:
    """The whole command: read, reconstruct every method, then write each result folder.

    The output folder is checked before any work; nothing is written unless every requested
    method succeeded, and then all methods replace their earlier results together.
    """
    scene = Scene(folder)
    methods = parse_methods(method)
    check_writable(scene.folder / "recon")
    load = StageTimer()
    with load("load"):
        views = load_views(scene, inputs, n_views, cfg.sfm.match.mask_threshold, cfg.sfm.min_views)
    needs_model = any(m != "sfm" for m in methods) or cfg.sfm.sole == "find"
    model = model_loader() if (model_loader and needs_model) else None
    results = run_methods(views, methods, cfg, model)
    gt = scene.gt_mesh()
    info = {"scene": str(scene.folder), "inputs": inputs, "views": [v.name for v in views],
            "config": to_dict(cfg)}
    with recon_writers(scene.folder, list(results)) as tmps:
        for name, res in tqdm(results.items(), desc="write + evaluate", unit="method", disable=None):
            res.timer.stages.update(load.stages)
            write_result(tmps[name], name, res, info, gt)
    return {name: scene.recon_dir(name) for name in results}


def model_loader(path, scene):
    """A loader of the foot model for :func:`reconstruct_scene` (called only when a method needs
    it): FIND from the export folder ``path`` (None: the vendored one), with a warning on stderr
    when ``scene`` was rendered with another model (its TOCs may not match the template)."""
    def load():
        model = load_model(path) if path else default_model()
        want = scene_model_digest(scene)
        if want and want != model.digest:
            print(f"warning: {scene} was rendered with foot model {want}, but this run uses "
                  f"{model.digest}: TOCs may not match the template (pass model=FOLDER)",
                  file=sys.stderr)
        return model
    return load


def check_pred_files(scene: Scene, names: list[str]) -> None:
    """Refuse ``pred/`` EXRs of views the scene does not have (left from an earlier scene or
    run: predict replaces ``pred/`` as a whole, so they cannot be its own)."""
    extra = sorted(set(scene.map_names("pred")) - set(scene.names()))
    if extra:
        raise InputError(f"{scene.folder / 'pred'} holds predictions for views the scene does not have: "
                         f"{extra[:5]} (stale files? rerun python -m train.predict scene={scene.folder})")

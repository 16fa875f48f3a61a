"""Camera poses from TOC correspondences, for photos taken without calibration.

TOC maps are dense correspondences between views: the matches FOCUS-SfM makes
(:func:`reconstruct.matching.match_views`, looked up in every view) become COLMAP keypoints
and matches; pycolmap's two-view geometry verifies each pair and its incremental mapper
registers the views with bundle adjustment, refining one focal length per photo size from a
phone-like prior (EXIF, or ``focal_ratio`` times the long side). COLMAP's frame is arbitrary
(scale, orientation): :func:`to_foot_frame` moves it to the world frame of the project
(metres, Z up, floor Z = 0, foot along X) with the similarity that maps the triangulated
tracks onto the mean FIND foot at their TOCs. Its scale is the mean foot's, so the metric
error is the foot's deviation from the mean (a reference in view fixes it).
"""
from __future__ import annotations

import tempfile
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

try:
    import pycolmap
except ImportError:  # pragma: no cover - a dependency of the project; _pycolmap says how to install it
    pycolmap = None

from foot.geometry.camera import Camera, intrinsics
from foot.console import silenced
from foot.geometry.toc import TocDecoder

from reconstruct.poses.config import PoseConfig
from reconstruct.matching import Tracks, match_views
from reconstruct.poses.side import decide_side
from reconstruct.similarity import robust_similarity
from reconstruct.triangulate import reprojection_errors, triangulate
from reconstruct.views import View


class PoseError(ValueError):
    """Poses could not be recovered (the message says which views and why)."""


@dataclass(frozen=True)
class PoseResult:
    """Recovered cameras (registered views only, COLMAP's frame until moved), the names
    of views left out, the mapper's mean reprojection error (pixels), and the TOC tracks the
    mapper worked from, restricted to the registered views (columns in ``cameras`` order)."""
    cameras: list[Camera]
    unregistered: list[str]
    reprojection_px: float
    n_points: int
    tracks: Tracks | None = None


def _pycolmap():
    """The pycolmap module; a missing one is a PoseError saying how to install it."""
    if pycolmap is None:  # pragma: no cover - a dependency of the project
        raise PoseError("pose recovery needs pycolmap (pip install pycolmap==4.2.1; make setup)")
    return pycolmap


def _write_database(path: Path, views: list[View], tracks: Tracks, focal: list[float], cfg: PoseConfig):
    """A COLMAP database: one SIMPLE_PINHOLE camera per photo size and prior focal length, the
    tracks' observations as keypoints, and every pair's matches with verified geometry."""
    pc = _pycolmap()
    rec = pc.Reconstruction()
    shared: dict[tuple, int] = {}  # one camera per image size and prior: photos of one phone
    for i, (view, f) in enumerate(zip(views, focal), start=1):
        c = view.camera
        key = (c.width, c.height, round(float(f), 3))
        if key not in shared:
            shared[key] = len(shared) + 1
            cam = pc.Camera(model="SIMPLE_PINHOLE", width=c.width, height=c.height,
                            params=[f, c.width / 2.0, c.height / 2.0], camera_id=shared[key])
            cam.has_prior_focal_length = True
            rec.add_camera_with_trivial_rig(cam)
        image = pc.Image()
        image.image_id, image.name, image.camera_id = i, f"{c.name}.png", shared[key]
        rec.add_image_with_trivial_frame(image)
    db = pc.Database.open(str(path))
    try:
        for cam in rec.cameras.values():
            db.write_camera(cam, use_camera_id=True)
        for rig in rec.rigs.values():
            db.write_rig(rig, use_rig_id=True)
        for frame in rec.frames.values():
            db.write_frame(frame, use_frame_id=True)
        for image in rec.images.values():
            db.write_image(image, use_image_id=True)
        keypoint = []
        cam_of = {im.image_id: im.camera_id for im in rec.images.values()}
        for v in range(len(views)):
            seen = tracks.valid[:, v]
            idx = np.full(len(tracks), -1)
            idx[seen] = np.arange(seen.sum())
            keypoint.append(idx)
            db.write_keypoints(v + 1, tracks.uv[seen, v].astype(np.float32))
        for a in range(len(views)):
            for b in range(a + 1, len(views)):
                both = tracks.valid[:, a] & tracks.valid[:, b]
                if both.sum() < cfg.min_matches:
                    continue
                m = np.stack([keypoint[a][both], keypoint[b][both]], 1).astype(np.uint32)
                db.write_matches(a + 1, b + 1, m)
                geometry = pc.estimate_two_view_geometry(
                    rec.cameras[cam_of[a + 1]], tracks.uv[tracks.valid[:, a], a].astype(np.float64),
                    rec.cameras[cam_of[b + 1]], tracks.uv[tracks.valid[:, b], b].astype(np.float64), m)
                db.write_two_view_geometry(a + 1, b + 1, geometry)
    finally:
        db.close()


def _mapper_options(cfg: PoseConfig):
    pc = _pycolmap()
    opts = pc.IncrementalPipelineOptions()
    opts.num_threads = cfg.threads
    opts.min_num_matches = cfg.min_matches
    opts.ba_refine_focal_length = cfg.refine_focal
    opts.ba_refine_extra_params = False
    return opts


def recover_poses(views: list[View], cfg: PoseConfig, rng: np.random.Generator,
                  focal_px: list[float] | None = None) -> PoseResult:
    """Poses of ``views`` (their cameras' poses are ignored, their sizes used) from TOC matches.

    ``focal_px``: prior focal length per view (pixels); None = ``cfg.focal_ratio`` times the
    long side. Raises :class:`PoseError` naming the views when fewer than ``cfg.min_views``
    register.
    """
    pc = _pycolmap()
    if len(views) < cfg.min_views:
        raise PoseError(f"need at least {cfg.min_views} photos with a foot, got {len(views)}")
    focal = focal_px or [cfg.focal_ratio * max(v.camera.width, v.camera.height) for v in views]
    tracks = match_views(views, cfg.match, rng)
    with tempfile.TemporaryDirectory(prefix="focus-poses-") as tmp:
        tmp = Path(tmp)
        _write_database(tmp / "database.db", views, tracks, focal, cfg)
        (tmp / "images").mkdir()
        with silenced():  # COLMAP logs from C
            models = pc.incremental_mapping(str(tmp / "database.db"), str(tmp / "images"),
                                            str(tmp / "sparse"), _mapper_options(cfg))
    if not models:
        raise PoseError(f"no two of the {len(views)} photos could be registered (too few TOC "
                        f"matches: check the predictions of {[v.name for v in views]})")
    rec = max(models.values(), key=lambda r: r.num_reg_images())
    res = _result(rec, views, cfg)
    return replace(res, tracks=registered_tracks(tracks, views, res.cameras))


def registered_tracks(tracks: Tracks, views: list[View], cameras: list[Camera]) -> Tracks:
    """``tracks`` over ``views`` narrowed to the columns of ``cameras`` (by name, in their
    order); a track's ``ref`` is -1 when its sampled view did not register."""
    col = {v.name: k for k, v in enumerate(views)}
    idx = np.array([col[c.name] for c in cameras])
    new = np.full(len(views), -1)
    new[idx] = np.arange(len(idx))
    return Tracks(tracks.uv[:, idx], tracks.valid[:, idx], tracks.normal[:, idx], tracks.toc,
                  tracks.toc_std, new[tracks.ref])


def _result(rec, views: list[View], cfg: PoseConfig) -> PoseResult:
    by_name = {im.name.rsplit(".", 1)[0]: im for im in rec.images.values() if im.has_pose}
    cams, missing = [], []
    for v in views:
        im = by_name.get(v.name)
        if im is None:
            missing.append(v.name)
            continue
        p = rec.cameras[im.camera_id].params  # f, cx, cy
        pose = im.cam_from_world()
        cams.append(Camera(K=intrinsics(float(p[0]), v.camera.width, v.camera.height, cx=float(p[1]),
                                        cy=float(p[2])),
                           R=np.asarray(pose.rotation.matrix()), t=np.asarray(pose.translation),
                           width=v.camera.width, height=v.camera.height, name=v.name))
    if len(cams) < cfg.min_views:
        raise PoseError(f"only {len(cams)} of {len(views)} photos registered (left out: {missing}); "
                        f"need {cfg.min_views}")
    odd = [c.name for c in cams if not 0.25 <= c.K[0, 0] / max(c.width, c.height) <= 4.0]
    if odd:
        raise PoseError(f"bundle adjustment gave implausible focal lengths for views {odd} "
                        f"({[round(float(c.K[0, 0])) for c in cams if c.name in odd]} px): the TOC "
                        "matches are too poor to register these photos (check their predictions)")
    return PoseResult(cams, missing, float(rec.compute_mean_reprojection_error()), rec.num_points3D())


def mean_foot_points(model, toc: np.ndarray) -> np.ndarray:
    """(N, 3) TOC -> the mean FIND foot's world points there (native side, rest placement)."""
    p = model.toc_lo + np.asarray(toc, float) * (model.toc_hi - model.toc_lo)
    return model.deform(p)


def to_foot_frame(cameras: list[Camera], views: list[View], model, cfg: PoseConfig,
                  rng: np.random.Generator, tracks: Tracks | None = None) -> tuple[list[Camera], dict]:
    """Move cameras from COLMAP's arbitrary frame to the world frame by the similarity that
    best maps their triangulated TOC tracks onto the mean FIND foot (either side, trimmed).

    ``tracks``: the mapper's tracks over ``cameras`` (:attr:`PoseResult.tracks`); None =
    match the views again with the recovered cameras. Returns the moved cameras and
    ``{"side", "scale", "rms_m", "scale_source"}``; the cameras then have the mean foot's
    scale, not a metric one.
    """
    side, s, R, t, rms, evidence = foot_similarity(cameras, views, model, cfg, rng, tracks)
    moved = [_moved(c, s, R, t) for c in cameras]
    return moved, {"side": side, **evidence, "scale": s, "rms_m": rms,
                   "scale_source": "mean FIND foot"}


def foot_similarity(cameras: list[Camera], views: list[View], model, cfg: PoseConfig,
                    rng: np.random.Generator, tracks: Tracks | None = None,
                    max_reproj_px: float | None = None, on_floor: bool = False):
    """(side, s, R, t, rms_m, side evidence): the trimmed similarity ``x' = s R x + t`` that
    maps the TOC tracks triangulated with ``cameras`` (those reprojecting within
    ``max_reproj_px``, default ``cfg.max_reproj_px``) onto the mean FIND foot at their TOCs,
    of the side the TOC orientation or the predictor names (:func:`reconstruct.poses.side.decide_side`),
    else of the side that fits better.
    ``on_floor``: the cameras' frame already has the floor at Z = 0 (a board or sheet), so R
    turns about Z only: a coarse TOC then cannot fit a foot's mirror image by turning it
    upside down."""
    if tracks is None:
        by_name = {v.name: v for v in views}
        posed = [replace(by_name[c.name], camera=c) for c in cameras]
        tracks = match_views(posed, cfg.match, rng)
    tracks = tracks.subset(tracks.valid.sum(1) >= 2)
    X = triangulate(tracks.uv, tracks.valid, cameras)
    err = reprojection_errors(X, tracks.uv, tracks.valid, cameras)
    limit = cfg.max_reproj_px if max_reproj_px is None else max_reproj_px
    ok = np.nanmax(np.where(tracks.valid, err, np.nan), axis=1) < limit
    if ok.sum() < 50:
        raise PoseError(f"only {ok.sum()} TOC tracks triangulate consistently: the poses are not usable")
    dst = mean_foot_points(model, tracks.toc[ok])
    best = None
    named, evidence = decide_side(views, TocDecoder(model), cfg.side_min_prob)
    for side in (named,) if named else ("right", "left"):
        target = dst * np.array([1.0, model.mirror_sign(side), 1.0])
        s, R, t, rms = robust_similarity(X[ok], target, yaw_only=on_floor)
        if best is None or rms / s < best[4] / best[1]:
            best = (side, s, R, t, rms)
    return (*best, evidence)


def _moved(cam: Camera, s: float, R: np.ndarray, t: np.ndarray) -> Camera:
    """``cam`` after the world moved by ``x' = s R x + t`` (same image, metric frame)."""
    R_new = cam.R @ R.T
    t_new = s * cam.t - R_new @ t
    return Camera(K=cam.K, R=R_new, t=t_new, width=cam.width, height=cam.height, name=cam.name)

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

With a reference in view (``board=``: the printed ArUco frame, or plain A4 / Letter paper)
its markers or corners fix the scale and the floor (:func:`reconstruct.reference.onto_board`)
or, when the TOC cameras fail or disagree with it, give the cameras themselves
(:func:`reconstruct.reference.posed_by_board`, planar calibration), which needs no fine TOC.
"""
from __future__ import annotations

import tempfile
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from foot.camera import Camera, intrinsics
from foot.console import silenced

from .config import PoseConfig
from .matching import Tracks, match_views
from .triangulate import reprojection_errors, triangulate
from .views import View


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
    try:
        import pycolmap  # noqa: PLC0415
    except ImportError as e:  # pragma: no cover - a dependency of the project
        raise PoseError("pose recovery needs pycolmap (pip install pycolmap==4.2.1; make setup)") from e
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
    side, s, R, t, rms = foot_similarity(cameras, views, model, cfg, rng, tracks)
    moved = [_moved(c, s, R, t) for c in cameras]
    return moved, {"side": side, "scale": s, "rms_m": rms, "scale_source": "mean FIND foot"}


def foot_similarity(cameras: list[Camera], views: list[View], model, cfg: PoseConfig,
                    rng: np.random.Generator, tracks: Tracks | None = None,
                    max_reproj_px: float | None = None):
    """(side, s, R, t, rms_m): the trimmed similarity ``x' = s R x + t`` that maps the TOC
    tracks triangulated with ``cameras`` (those reprojecting within ``max_reproj_px``,
    default ``cfg.max_reproj_px``) onto the mean FIND foot at their TOCs."""
    from .similarity import robust_similarity  # noqa: PLC0415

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
    for side in ("right", "left"):
        target = dst * np.array([1.0, model.mirror_sign(side), 1.0])
        s, R, t, rms = robust_similarity(X[ok], target)
        if best is None or rms / s < best[4] / best[1]:
            best = (side, s, R, t, rms)
    return best


def _moved(cam: Camera, s: float, R: np.ndarray, t: np.ndarray) -> Camera:
    """``cam`` after the world moved by ``x' = s R x + t`` (same image, metric frame)."""
    R_new = cam.R @ R.T
    t_new = s * cam.t - R_new @ t
    return Camera(K=cam.K, R=R_new, t=t_new, width=cam.width, height=cam.height, name=cam.name)


# ---- command: photos (images + predictions, no cameras) -> cameras.json -------------------
@dataclass(frozen=True)
class PosesArgs:
    """scene: a folder of photos (``images/`` or ``rgb/``) and their ``pred/`` (or ``oracle/``)
    EXRs, without cameras; inputs: pred | oracle; focal_px: prior focal length of every view
    (None: from EXIF, else ``pose.focal_ratio`` times the long side); overwrite: replace an
    existing cameras.json; seed: sampling seed; board: what the foot stands on
    (``foot.board.REFERENCES``: the printed marker frame aruco_a3, or plain paper a4 /
    letter), which fixes the metric scale and the floor, None = scale from the mean FIND
    foot; poses_from: where the cameras come from: toc (TOC matches and COLMAP's mapper; a
    board then only fixes scale and floor), board (the board's markers or the sheet's
    corners alone, planar calibration: works with coarse predictions), auto = toc, and with
    a board in view the board's cameras when the TOC ones fail or disagree with it
    (``pose.board_max_rms_mm``); pose: :class:`reconstruct.config.PoseConfig`."""
    scene: str | None = None
    inputs: str = "pred"
    focal_px: float | None = None
    board: str | None = None
    poses_from: str = "auto"
    overwrite: bool = False
    seed: int = 0
    pose: PoseConfig = field(default_factory=PoseConfig)

    def validate(self) -> None:
        if not self.scene:
            raise ValueError("scene=DIR is required (python -m reconstruct.poses --help)")
        if self.inputs not in ("pred", "oracle"):
            raise ValueError(f"inputs must be pred or oracle, got {self.inputs!r}")
        if self.poses_from not in ("auto", "toc", "board"):
            raise ValueError(f"poses_from must be auto, toc or board, got {self.poses_from!r}")
        if self.poses_from == "board" and self.board is None:
            raise ValueError("poses_from=board needs board=NAME (the printed board in view)")
        from foot.board import REFERENCES  # noqa: PLC0415

        if self.board is not None and self.board not in REFERENCES:
            raise ValueError(f"board must be one of {sorted(REFERENCES)} or null, got {self.board!r}")


#: what a scale taken from the mean FIND foot may be off by (the spread of adult foot sizes)
MEAN_FOOT_SCALE_ERROR = 0.07
#: the TOC error (median, box units) below which poses from TOC matches alone stay within
#: 1 deg / 5 mm on the Blender A4 scene (benchmarks/poses_curve.py, README)
TOC_ONLY_MAX_ERROR = 0.003


def exif_focal_px(path: Path, width: int, height: int) -> float | None:
    """Focal length in pixels from a photo's EXIF 35 mm-equivalent focal length (None if absent)."""
    from PIL import Image  # noqa: PLC0415

    try:
        with Image.open(path) as im:
            f35 = im.getexif().get_ifd(0x8769).get(0xA405)
    except (OSError, AttributeError):
        return None
    if not f35:
        return None
    return float(f35) * float(np.hypot(width, height)) / float(np.hypot(36.0, 24.0))


def photo_views(folder: Path, inputs: str) -> tuple[list[View], dict[str, str]]:
    """Views (placeholder cameras: size only) of every ``folder/INPUTS/NAME.exr`` and the
    photo of each (relative path), from ``images/`` or ``rgb/``."""
    from foot.exr import read_maps  # noqa: PLC0415
    from foot.scene import IMAGE_EXTS  # noqa: PLC0415

    from .views import view_from_maps  # noqa: PLC0415

    maps_dir = folder / inputs
    files = sorted(maps_dir.glob("*.exr")) if maps_dir.is_dir() else []
    if not files:
        raise PoseError(f"{maps_dir}: no {inputs} EXRs (run python -m train.predict scene={folder} first)")
    views, photos = [], {}
    for p in files:
        maps = read_maps(p)
        h, w = maps["mask"].shape[:2]
        cam = Camera(K=intrinsics(float(max(w, h)), w, h), R=np.eye(3), t=np.zeros(3), width=w, height=h,
                     name=p.stem)
        views.append(view_from_maps(cam, maps, source=str(p)))
        for sub in ("images", "rgb"):
            hit = next((folder / sub / f"{p.stem}{e}" for e in IMAGE_EXTS if (folder / sub / f"{p.stem}{e}").is_file()),
                       None)
            if hit is not None:
                photos[p.stem] = str(hit.relative_to(folder))
                break
    return views, photos


def run_poses(args: PosesArgs) -> dict:
    """Recover the cameras of a photo folder and write them (see module doc); returns the report."""
    from foot.atomic import check_writable, write_json_atomic  # noqa: PLC0415
    from foot.colmap import write_model_text  # noqa: PLC0415
    from foot.model import default_model  # noqa: PLC0415
    from foot.scene import write_cameras  # noqa: PLC0415

    folder = Path(args.scene)
    if not folder.is_dir():
        raise PoseError(f"scene folder not found: {folder}")
    if (folder / "cameras.json").is_file() and not args.overwrite:
        raise PoseError(f"{folder / 'cameras.json'} exists: this folder is calibrated (overwrite=true replaces it)")
    check_writable(folder)
    views, photos = photo_views(folder, args.inputs)
    views = [v for v in views if v.mask.sum() >= 100]
    focal = [args.focal_px or exif_focal_px(folder / photos.get(v.name, ""), v.camera.width, v.camera.height)
             or args.pose.focal_ratio * max(v.camera.width, v.camera.height) for v in views]
    from .reference import posed_by_board  # noqa: PLC0415

    rng = np.random.default_rng(args.seed)
    toc_failed = None
    if args.poses_from != "board":
        try:
            cams, unregistered, reproj, points, frame, warning = _posed_by_toc(views, folder, photos, focal,
                                                                               args, rng)
            if args.board and args.poses_from == "auto" and frame["board_rms_mm"] > args.pose.board_max_rms_mm:
                toc_failed = (f"the board fits the TOC cameras to {frame['board_rms_mm']:.1f} mm RMS "
                              f"(> {args.pose.board_max_rms_mm} mm)")
        except PoseError as e:
            if not (args.board and args.poses_from == "auto"):
                raise
            toc_failed = str(e)
    if args.poses_from == "board" or toc_failed:
        cams, unregistered, reproj, frame = posed_by_board(views, folder, photos, args.board, focal,
                                                           default_model(), args.pose, rng)
        points, warning = 0, None
        frame["toc_poses"] = toc_failed or "not tried (poses_from=board)"
    write_model_text(folder / "sparse" / "0", cams, [photos.get(c.name, f"{c.name}.png") for c in cams])
    write_cameras(folder, cams, image_paths=photos)
    report = {"registered": [c.name for c in cams], "unregistered": unregistered,
              "reprojection_px": reproj, "points": points,
              "focal_px": {c.name: float(c.K[0, 0]) for c in cams}, **frame, "warning": warning}
    write_json_atomic(folder / "poses.json", report)
    return report


def _posed_by_toc(views, folder, photos, focal, args: PosesArgs, rng):
    """Cameras from TOC matches (COLMAP's mapper), moved to the foot frame; a board, when
    given, then fixes scale and floor. Returns (cameras, unregistered, RMS px, 3D points,
    frame, warning)."""
    from foot.model import default_model  # noqa: PLC0415

    from .reference import onto_board  # noqa: PLC0415

    result = recover_poses(views, args.pose, rng, focal)
    cams, frame = to_foot_frame(result.cameras, views, default_model(), args.pose, rng, result.tracks)
    frame["pose_source"] = "toc"
    warning = (f"no reference in view: metric scale from the mean FIND foot, expect an error "
               f"of about {100 * MEAN_FOOT_SCALE_ERROR:.0f} % in every length; and poses from TOC matches "
               f"alone are within 1 deg / 5 mm only for a TOC error below about {TOC_ONLY_MAX_ERROR} "
               f"(benchmarks/poses_curve.py; the shipped predictor's is about 0.06): stand on a sheet "
               f"of paper (board=a4 or letter) for poses that do not depend on it")
    if args.board:
        cams, board = onto_board(cams, views, folder, photos, args.board)
        frame, warning = {**frame, **board}, None
    return cams, result.unregistered, result.reprojection_px, result.n_points, frame, warning


def main(argv: list[str] | None = None) -> None:
    """``python -m reconstruct.poses scene=DIR [inputs=pred|oracle] [focal_px=F] [pose.KEY=V]``."""
    import sys  # noqa: PLC0415

    from foot.config import from_cli  # noqa: PLC0415
    from foot.errors import cli_errors  # noqa: PLC0415

    with cli_errors():
        args = from_cli(PosesArgs, sys.argv[1:] if argv is None else argv, USAGE)
        report = run_poses(args)
    print(f"registered {len(report['registered'])} views ({report['reprojection_px']:.2f} px), "
          f"{report['side']} foot; left out: {report['unregistered'] or 'none'}")
    if report['warning']:
        print(f"warning: {report['warning']}", file=sys.stderr)


USAGE = """usage: python -m reconstruct.poses scene=DIR [inputs=pred|oracle] [focal_px=F] [overwrite=false]
       [board=aruco_a3] [poses_from=auto|toc|board]

Camera poses of photos taken without calibration, from the TOC correspondences of their
predictions (DIR/pred/NAME.exr): writes DIR/cameras.json, DIR/sparse/0 (COLMAP text model)
and DIR/poses.json, in the world frame of the mean FIND foot (metres, floor Z = 0). With
board=NAME in view the cameras come from the board's markers (metric, floor from the sheet)
unless poses_from=toc."""


if __name__ == "__main__":
    from reconstruct.poses import main as _main  # the module's own PoseError, not a __main__ copy

    _main()

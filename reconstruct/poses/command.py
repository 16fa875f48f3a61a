"""The work of ``python -m reconstruct.poses`` (:mod:`reconstruct.poses.__main__`: its keys,
:class:`reconstruct.poses.args.PosesArgs`): the cameras of a folder of photos taken without
calibration, from their predictions (DIR/pred/NAME.exr), written as DIR/cameras.json, a
COLMAP text model (DIR/sparse/0) and a report (DIR/poses.json).

Without a reference in view the cameras come from TOC matches (:mod:`reconstruct.poses.toc_poses`,
COLMAP's mapper) in the world frame of the mean FIND foot. With a reference (``board=``: the
printed ArUco frame, or plain A4 / Letter paper) its markers or sides fix the scale and the
floor (:func:`reconstruct.poses.reference.onto_board`) or, when the TOC cameras fail or disagree
with it, give the cameras themselves (:func:`reconstruct.poses.reference.posed_by_board`: the
board's planar calibration, or the sheet's side fit), which needs no fine TOC.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

from foot.geometry.camera import Camera, intrinsics
from foot.io.atomic import check_writable, write_json_atomic
from foot.io.exr import read_maps
from foot.model.numpy_model import default_model
from foot.scene.cameras import write_cameras
from foot.scene.colmap import write_model_text
from foot.scene.folder import IMAGE_EXTS

from reconstruct.poses.args import PosesArgs
from reconstruct.poses.reference import onto_board, posed_by_board
from reconstruct.poses.toc_poses import PoseError, recover_poses, to_foot_frame
from reconstruct.views import View, view_from_maps


#: what a scale taken from the mean FIND foot may be off by (the spread of adult foot sizes)
MEAN_FOOT_SCALE_ERROR = 0.07
#: the TOC error (median, box units) below which poses from TOC matches alone stay within
#: 1 deg / 5 mm on the Blender A4 scene (benchmarks/poses_curve.py, README)
TOC_ONLY_MAX_ERROR = 0.003


def exif_focal_px(path: Path, width: int, height: int) -> float | None:
    """Focal length in pixels from a photo's EXIF 35 mm-equivalent focal length (None if absent)."""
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

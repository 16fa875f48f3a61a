"""Metric scale, the floor and, when need be, the cameras from a reference the foot stands
on: the printed ArUco board (reconstruct.poses.scale) or a plain sheet of paper
(reconstruct.poses.sheet). :func:`onto_board` fixes the scale and floor of cameras recovered from
TOC matches (reconstruct.poses); :func:`posed_by_board` poses the photos from the reference
alone (a board's marker corners by planar calibration, reconstruct.poses.scale; a sheet's sides,
three or four a photo, by reconstruct.poses.sheet_fit). Either way the foot keeps its heading and origin in the floor plane
(:func:`heading_only`).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from foot.board import REFERENCES, Sheet
from foot.geometry.camera import Camera
from foot.io.photo import read_photo, to_uint8

from reconstruct.poses.config import PoseConfig
from reconstruct.poses.scale import BoardError, board_cameras, detect_markers, fit_board
from reconstruct.poses.sheet import find_sheet, order_by_foot
from reconstruct.poses.consensus import camera_votes
from reconstruct.poses.flip import best_iou, check_turns, choose_quarters
from reconstruct.poses.sheet_fit import FootCue, sheet_cameras
from reconstruct.poses.toc_poses import PoseError, _moved, foot_similarity
from reconstruct.views import View


def heading_only(s: float, R: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rigid motion (Rz, t) about the floor's normal that gives a metric, floor-levelled
    frame the foot's heading and origin in the floor plane, from the similarity
    ``x' = s R x + t`` onto the foot frame; lengths and the floor plane stay."""
    x = R.T @ np.array([1.0, 0.0, 0.0])  # the foot's X axis in the levelled frame
    yaw = np.arctan2(x[1], x[0])
    Rz = np.array([[np.cos(yaw), np.sin(yaw), 0.0], [-np.sin(yaw), np.cos(yaw), 0.0], [0.0, 0.0, 1.0]])
    origin = -R.T @ t / s
    origin[2] = 0.0
    return Rz, -Rz @ origin


def board_detections(views: list[View], folder: Path, photos: dict[str, str], target) -> list:
    """What of ``target`` every view's photo shows, in prediction pixels: for a
    :class:`foot.board.Board` marker id -> (4, 2) corner pixels; for a plain
    :class:`foot.board.Sheet` a :class:`reconstruct.poses.sheet.SheetSighting` or None."""
    out = []
    for view in views:
        if view.name not in photos:
            raise PoseError(f"view {view.name!r}: no photo to find the {target.name} sheet in")
        rgb = to_uint8(read_photo(folder / photos[view.name]))  # upright, 16-bit scaled
        scale = view.camera.width / rgb.shape[1]  # photo pixels -> prediction pixels
        if isinstance(target, Sheet):
            paper = None if view.paper is None else _at_photo_size(view.paper, rgb.shape[:2]) > 0.5
            sighting = find_sheet(rgb, foot=_foot_mask(view, rgb.shape[:2]), paper=paper)
            out.append(None if sighting is None else sighting.scaled(scale))
        else:
            out.append({i: c * scale for i, c in detect_markers(rgb, target).items()})
    return out


def _as_markers(detections: list, views: list[View], target) -> list[dict]:
    """Sheet sightings as one four-cornered marker (id 0) where all four corners are seen,
    put in the sheet's order by the foot on it; board detections as they are."""
    if not isinstance(target, Sheet):
        return detections
    out = []
    for sighting, view in zip(detections, views):
        ends = heel_and_toe(view)
        corners = None if sighting is None else sighting.corners
        out.append({} if corners is None or ends is None else {0: order_by_foot(corners, target.sheet_m, *ends)})
    return out


def _foot_mask(view: View, shape: tuple[int, int]) -> np.ndarray:
    """The view's foot mask at the photo's size (nearest pixel)."""
    return _at_photo_size(view.mask, shape) > 0


def _at_photo_size(image: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """A view's (h, w) map at the photo's size ``shape`` (H, W), nearest pixel."""
    rows = (np.arange(shape[0]) + 0.5) * image.shape[0] / shape[0]
    cols = (np.arange(shape[1]) + 0.5) * image.shape[1] / shape[1]
    return image[rows.astype(int)[:, None], cols.astype(int)[None, :]]


def heel_and_toe(view: View, min_fit: float = 0.5) -> tuple[np.ndarray, np.ndarray] | None:
    """Image points (pixels) of the view's heel and toes: the centroids of TOC x < 0.3 and
    x > 0.7 when both are seen, else two points on the foot along the image direction in
    which TOC x grows (a plane fitted to TOC x over the foot's pixels, when it explains at
    least ``min_fit`` of x's variance: a foot seen from the side with its heel behind the
    leg); None when neither tells."""
    rows, cols = np.nonzero(view.mask)
    x = view.toc[rows, cols, 0]
    uv = np.stack([cols, rows], 1) + 0.5
    heel, toe = x < 0.3, x > 0.7
    if heel.sum() >= 10 and toe.sum() >= 10:
        return uv[heel].mean(0), uv[toe].mean(0)
    if len(x) < 30:
        return None
    A = np.c_[uv - uv.mean(0), np.ones(len(x))]
    coef, *_ = np.linalg.lstsq(A, x, rcond=None)
    fitted = 1.0 - np.var(x - A @ coef) / max(np.var(x), 1e-12)
    g = coef[:2]
    if fitted < min_fit or np.linalg.norm(g) < 1e-9:
        return None
    g = g / np.linalg.norm(g)
    reach = float(np.std((uv - uv.mean(0)) @ g))
    return uv.mean(0) - reach * g, uv.mean(0) + reach * g


def foot_cue(view: View, min_lean: float = 0.15):
    """Which way the foot points in the view (:class:`reconstruct.poses.sheet_fit.FootCue`): its
    heel and toes when both are seen, else the mean TOC x of what is seen when that leans
    at least ``min_lean`` towards the heel or the toes; None when neither tells."""
    if not view.mask.any():
        return None
    ends = heel_and_toe(view)
    mean_x = float(view.toc[view.mask][:, 0].mean())
    if ends is None and abs(mean_x - 0.5) < min_lean:
        return None
    return FootCue(ends, mean_x)


def _seen(detection) -> int:
    """Markers (a board) or sides (a sheet) one photo shows."""
    return len(detection) if isinstance(detection, dict) else 0 if detection is None else detection.seen


def onto_board(cameras: list[Camera], views: list[View], folder: Path, photos: dict[str, str],
               board_name: str) -> tuple[list[Camera], dict]:
    """Metric scale and floor from the board (or sheet) in the photos (reconstruct.poses.scale).

    The cameras (in the foot frame at the mean foot's scale) are moved by the similarity onto
    the board, then turned about Z and shifted in the floor plane back to the foot's heading
    and origin: lengths and the floor come from the board, the axes from the foot.
    """
    target = REFERENCES[board_name]
    by_name = {v.name: v for v in views}
    seen = [by_name[c.name] for c in cameras]
    detections = _as_markers(board_detections(seen, folder, photos, target), seen, target)
    try:
        fit = fit_board(cameras, detections, target, 1 if isinstance(target, Sheet) else 3)
    except BoardError as e:
        raise PoseError(str(e)) from e
    Rz, t = heading_only(1.0 / fit.scale, fit.R.T, -fit.R.T @ fit.t / fit.scale)
    moved = [_moved(c, fit.scale, Rz @ fit.R, Rz @ fit.t + t) for c in cameras]
    return moved, {"scale_source": f"board {board_name}", "board_scale": fit.scale,
                   "board_corners": fit.corners, "board_rms_mm": fit.rms_mm}


def check_foot_length(model, scale: float, bounds: tuple[float, float], board_name: str,
                      unposed: list[str]) -> float:
    """The foot's length (metres) in a board's metric frame: the FIND template's length (its
    TOC box along X, heel to toe) over ``scale``, the similarity's scale from those cameras'
    TOC tracks onto the mean foot. Outside ``bounds`` (``pose.foot_length_m``) it raises
    PoseError: no foot is that size, so the cameras are wrong."""
    length = float(model.toc_hi[0] - model.toc_lo[0]) / scale
    lo, hi = bounds
    if not lo <= length <= hi:
        raise PoseError(f"the cameras posed from the {board_name} make the foot {length * 1000:.0f} mm long, "
                        f"which no foot is ({lo * 1000:.0f}-{hi * 1000:.0f} mm, pose.foot_length_m): the "
                        f"{board_name} was found wrong in too many photos (left out already: {sorted(unposed)})")
    return length


def unvoted_kept(turn: dict | None, judged: bool, min_iou: float) -> bool:
    """Whether a sheet camera that no pair of cameras voted on stays: only when the
    silhouettes could judge (``judged``: the masks fit the hull well enough) and its mask fits
    the others' hull by ``min_iou`` either way round (``turn``: its ``check_turns`` report).
    photos_unseen s7016: a camera a quarter turn off that no pair voted on had fitted at 0.45
    where the silhouettes could not judge; s7008: a right one fitted at 0.65 where they could."""
    return bool(judged and turn is not None and best_iou(turn) >= min_iou)


def checked_sheet_cameras(cameras: list[Camera], views: list[View], sheet: Sheet, cfg: PoseConfig,
                          rng: np.random.Generator):
    """A plain sheet's cameras after the half-turn check (:func:`reconstruct.poses.flip.check_turns`;
    those whose mask fits the others' hull neither way left out) and less those the others
    disagree with (:func:`reconstruct.poses.consensus.camera_votes`; one no pair voted on:
    :func:`unvoted_kept`). Returns (cameras,
    turns, judged, votes); fewer than ``cfg.min_views`` that agree is a PoseError."""
    by_name = {v.name: v for v in views}
    cams, turns, judged = check_turns(cameras, [by_name[c.name].mask for c in cameras],
                                      sheet.sheet_m, cfg.flip_margin, cfg.min_hull_iou)
    astray = {n for n, r in turns.items() if best_iou(r) < cfg.min_silhouette_iou}
    if judged and len(cams) - len(astray) >= cfg.min_views:
        cams = [c for c in cams if c.name not in astray]
    votes = camera_votes(cams, views, sheet.sheet_m, cfg.agree, cfg.match, rng)
    for name, v in votes.items():
        if v["kept"] is None:
            v["kept"] = unvoted_kept(turns.get(name), judged, cfg.min_silhouette_iou)
    agreeing = [c for c in cams if votes[c.name]["kept"]]
    if len(agreeing) < cfg.min_views:
        raise PoseError(f"only {len(agreeing)} of the {len(cams)} cameras posed from the {sheet.name} sheet "
                        f"agree on where the foot stands ({[c.name for c in agreeing]}); need {cfg.min_views}")
    return agreeing, turns, judged, votes


def posed_by_board(views: list[View], folder: Path, photos: dict[str, str], board_name: str,
                   focal: list[float], model, cfg: PoseConfig, rng: np.random.Generator):
    """Cameras from the board (or sheet) alone (:func:`reconstruct.poses.scale.board_cameras`:
    metric, sheet at Z = 0; a plain sheet's cameras checked for a half turn against the foot's
    silhouettes and left out when their mask fits the others' hull neither way or the other
    cameras disagree with them, :func:`checked_sheet_cameras`), turned about Z and shifted in
    the floor plane to the foot's heading and origin (from the TOC tracks triangulated with
    them). Returns (cameras, unposed names, RMS px, frame)."""
    target = REFERENCES[board_name]
    detections = board_detections(views, folder, photos, target)
    sizes = [(v.name, v.camera.width, v.camera.height) for v in views]
    try:
        if isinstance(target, Sheet):
            posed = sheet_cameras(sizes, detections, [foot_cue(v) for v in views], target, focal,
                                  max_std_mm=cfg.sheet_max_std_mm, cue_margin=cfg.sheet_cue_margin,
                                  four_side=(cfg.sheet_four_side_px, cfg.sheet_false_side_ratio))
        else:
            posed = board_cameras(sizes, detections, target, focal, cfg.board_min_markers)
    except BoardError as e:
        raise PoseError(str(e)) from e
    if len(posed.cameras) < cfg.min_views:
        raise PoseError(f"only {len(posed.cameras)} of {len(views)} photos show the {board_name} sheet "
                        f"well enough (left out: {posed.unposed}); need {cfg.min_views}")
    posed_cams, turns, judged, votes, quarters = posed.cameras, {}, False, {}, {}
    if isinstance(target, Sheet):  # a rectangle fits either way round: the silhouettes tell
        posed_cams, turns, judged, votes = checked_sheet_cameras(posed_cams, views, target, cfg, rng)
        chosen, quarters = choose_quarters(posed.undecided, posed_cams, {v.name: v.mask for v in views},
                                           target.sheet_m, cfg.quarter_margin, cfg.min_silhouette_iou)
        posed_cams = sorted(posed_cams + chosen, key=lambda c: c.name)
    named = {c.name for c in posed_cams}
    unposed = [n for n in posed.unposed if n not in named] + sorted({c.name for c in posed.cameras} - named)
    side, s, R, t, rms, evidence = foot_similarity(posed_cams, views, model, cfg, rng,
                                                   max_reproj_px=cfg.heading_reproj_px, on_floor=True)
    length = check_foot_length(model, s, cfg.foot_length_m, board_name, unposed)
    Rz, shift = heading_only(s, R, t)
    cams = [_moved(c, 1.0, Rz, shift) for c in posed_cams]
    frame = {"side": side, **evidence, "scale": 1.0, "rms_m": rms,
             "turned_by_silhouettes": sorted(n for n, r in turns.items() if r["turned"]),
             "quarter_turns": quarters,
             "camera_votes": votes,
             "silhouettes_judged": bool(turns) and judged,
             "silhouette_iou": {n: round(r["iou_turned" if r["turned"] else "iou"], 3) for n, r in turns.items()},
             "scale_source": f"board {board_name}",
             "pose_source": f"board {board_name}", "mean_foot_scale": s, "mean_foot_length_m": length,
             "board_seen": {v.name: _seen(d) for v, d in zip(views, detections)}}
    return cams, unposed, posed.rms_px, frame

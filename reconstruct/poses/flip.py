"""Which way round each photo sees the sheet, from the foot's silhouettes.

A rectangle looks the same turned by 180 deg, so a camera fitted to the sheet's sides is
right either way round; the foot on it decides (``reconstruct.poses.sheet_fit.FootCue``, from
the predicted TOC). A photo from behind the heel, where the predictor may read the heel as
toes, then gets a camera turned 180 deg about the sheet's centre. The silhouettes tell
without the TOC: the foot's visual hull carved by the other photos (a foot is no shape that
a half turn maps onto itself: the ankle stands over the heel) projects onto the photo's mask
when its camera is the right way round, and elsewhere when it is turned. Each camera is
scored both ways by the IoU of its mask with the hull's projection (the long side shrunk to
about 160 pixels) and turned when that wins by ``PoseConfig.flip_margin``.

Frames: the sheet's (metres, sheet centred at the origin in Z = 0, +Z up); cameras OpenCV
world-to-camera as everywhere. Masks are the views' (H, W) bool foot masks at the cameras'
pixel size.
"""
from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np

from foot.geometry.camera import Camera

#: the half turn about the sheet's Z axis (the rectangle's own symmetry)
HALF_TURN = np.diag([-1.0, -1.0, 1.0])
#: hull samples per metre (5 mm voxels) and the height they reach (metres)
STEP_M, TOP_M = 0.005, 0.12
#: masks are compared with their long side shrunk to about this many pixels (a 5 mm voxel is
#: then about a pixel of a foot filling the frame)
COMPARE_PX = 160


def turned(camera: Camera) -> Camera:
    """The camera that sees the sheet turned by 180 deg about its centre: the same image of
    the rectangle, its ends swapped (``R' = R diag(-1, -1, 1)``, ``t' = t``)."""
    return replace(camera, R=camera.R @ HALF_TURN)


def hull_points(cameras: list[Camera], masks: list[np.ndarray], extent: tuple[float, float],
                margin_m: float = 0.06) -> np.ndarray:
    """(N, 3) sheet-frame points (metres) of the foot's visual hull: samples of the box over
    the sheet (``extent`` (length, width) metres, plus ``margin_m``), 0 to 12 cm high, that
    fall inside the mask of every camera that sees them but one, and are seen by three."""
    pts = _grid(extent, margin_m)
    return _carved(pts, [_looked_up(cam, mask, pts) for cam, mask in zip(cameras, masks)])


def _grid(extent: tuple[float, float], margin_m: float = 0.06) -> np.ndarray:
    """(N, 3) sheet-frame samples (metres) of the box over the sheet (``extent`` (length,
    width) plus ``margin_m``), every :data:`STEP_M` up to :data:`TOP_M` high."""
    L, W = extent[0] / 2 + margin_m, extent[1] / 2 + margin_m
    axes = [np.arange(-L, L, STEP_M), np.arange(-W, W, STEP_M), np.arange(STEP_M / 2, TOP_M, STEP_M)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)


def _carved(pts: np.ndarray, looks: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """The ``pts`` (N, 3) inside the mask of every camera that sees them but one, and seen
    by three, from each camera's :func:`_looked_up` (inside, seen) per point."""
    seen = sum((ok.astype(int) for _, ok in looks), np.zeros(len(pts), int))
    inside = sum((hit.astype(int) for hit, _ in looks), np.zeros(len(pts), int))
    return pts[(seen >= 3) & (inside >= seen - 1)]


def silhouette_iou(camera: Camera, mask: np.ndarray, points: np.ndarray) -> float:
    """IoU (0..1) of ``mask`` (H, W) bool with the pixels ``points`` (N, 3) project to, both
    with the long side shrunk to about :data:`COMPARE_PX`; 0 when either is empty."""
    k = _shrink(mask.shape)
    small = _shrunk(mask, k)
    uv, depth = camera.project(points)
    cols, rows = (uv / k).astype(int).T
    ok = (depth > 0) & (cols >= 0) & (rows >= 0) & (cols < small.shape[1]) & (rows < small.shape[0])
    drawn = np.zeros_like(small)
    drawn[rows[ok], cols[ok]] = True
    drawn = cv2.dilate(drawn.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    union = (drawn | small).sum()
    return float((drawn & small).sum() / union) if union else 0.0


def check_turns(cameras: list[Camera], masks: list[np.ndarray], extent: tuple[float, float],
                margin: float, min_hull_iou: float) -> tuple[list[Camera], dict[str, dict], bool]:
    """The cameras with each one turned (:func:`turned`) whose mask the hull of the others
    fits better that way by more than ``margin`` (IoU), best gain first, one at a time (a
    turned camera carves the others' hull wrongly) and at most a third of them (the
    silhouettes cannot tell all of them turned from none: the foot's TOC does). Nothing is
    turned when the masks fit the hull of the others worse than ``min_hull_iou`` (median
    IoU as posed): masks that spill or miss carve no foot to judge by. Returns (cameras, per
    camera name ``{"iou": as posed, "iou_turned": turned, "turned": bool}``, whether the
    check could judge); with fewer than four cameras nothing is checked (three are needed
    to carve, besides the one scored)."""
    cams = list(cameras)
    if len(cams) < 4:
        return cams, {}, False
    pts = _grid(extent)
    looks = [_looked_up(cam, mask, pts) for cam, mask in zip(cams, masks)]  # renewed for a turned camera
    scores = [_both_ways(cams, masks, k, pts, looks) for k in range(len(cams))]
    judged = float(np.median([a for a, _ in scores])) >= min_hull_iou
    flipped: set[int] = set()
    while judged and len(flipped) < len(cams) // 3:
        gains = [b - a for a, b in scores]
        k = int(np.argmax(gains))
        if gains[k] <= margin:
            break
        cams[k] = turned(cams[k])
        looks[k] = _looked_up(cams[k], masks[k], pts)
        flipped ^= {k}
        scores = [_both_ways(cams, masks, j, pts, looks) for j in range(len(cams))]
    report = {cams[j].name: {"iou": a, "iou_turned": b, "turned": j in flipped} for j, (a, b) in enumerate(scores)}
    return cams, report, judged


def _both_ways(cams: list[Camera], masks: list[np.ndarray], k: int, pts: np.ndarray,
               looks: list[tuple[np.ndarray, np.ndarray]]) -> tuple[float, float]:
    """(IoU as posed, IoU turned) of camera ``k``'s mask with the hull the others carve from
    the grid ``pts`` (their :func:`_looked_up` in ``looks``)."""
    hull = _carved(pts, looks[:k] + looks[k + 1:])
    if len(hull) == 0:
        return 0.0, 0.0
    return silhouette_iou(cams[k], masks[k], hull), silhouette_iou(turned(cams[k]), masks[k], hull)


def _looked_up(camera: Camera, mask: np.ndarray, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(inside the mask, seen in the image) per point (N,) bool."""
    uv, depth = camera.project(pts)
    cols, rows = np.floor(uv).astype(int).T
    ok = (depth > 0) & (cols >= 0) & (rows >= 0) & (cols < mask.shape[1]) & (rows < mask.shape[0])
    hit = np.zeros(len(pts), bool)
    hit[ok] = mask[rows[ok], cols[ok]]
    return hit, ok


def _shrink(shape: tuple[int, int]) -> int:
    """The block size that brings an (H, W) image's long side to about :data:`COMPARE_PX`."""
    return max(1, int(round(max(shape) / COMPARE_PX)))


def _shrunk(mask: np.ndarray, k: int) -> np.ndarray:
    """(H // k, W // k) bool: where at least half of each k x k block is mask."""
    h, w = (mask.shape[0] // k) * k, (mask.shape[1] // k) * k
    return mask[:h, :w].reshape(h // k, k, w // k, k).mean((1, 3)) >= 0.5


def best_iou(report: dict) -> float:
    """The IoU of one camera's :func:`check_turns` report the better way round (as posed or
    turned): how well its mask fits the others' hull at all."""
    return max(report["iou"], report["iou_turned"])


def choose_quarters(undecided: dict[str, list[Camera]], cameras: list[Camera], masks: dict[str, np.ndarray],
                    extent: tuple[float, float], margin: float, min_iou: float) -> tuple[list[Camera], dict]:
    """The camera of each view whose quarter turn the sheet and the foot's TOC could not tell
    (``undecided``: name -> its cameras, each way it may be turned,
    :class:`reconstruct.poses.scale.BoardCameras`): the one whose projection of the hull that
    ``cameras`` carve (at least three) fits the view's mask (``masks``: name -> (H, W) bool)
    better than every other way by more than ``margin`` (IoU) and by at least ``min_iou``; a
    view where none does is left out. Returns (the cameras chosen,
    per view ``{"iou": [IoU of each], "chosen": index or None}``)."""
    if len(cameras) < 3 or not undecided:
        return [], {}
    hull = hull_points(cameras, [masks[c.name] for c in cameras], extent)
    chosen, report = [], {}
    for name, ways in sorted(undecided.items()):
        iou = [silhouette_iou(c, masks[name], hull) if len(hull) else 0.0 for c in ways]
        best = int(np.argmax(iou))
        ok = iou[best] >= min_iou and iou[best] - max(iou[:best] + iou[best + 1:]) > margin
        report[name] = {"iou": [round(x, 3) for x in iou], "chosen": best if ok else None}
        if ok:
            chosen.append(ways[best])
    return chosen, report

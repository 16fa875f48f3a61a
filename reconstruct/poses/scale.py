"""Metric scale and the floor plane from a printed ArUco board (foot.board) seen in the photos.

Cameras recovered from TOC matches (reconstruct.poses) live in an arbitrary similarity frame.
Every marker corner found in two or more photos is triangulated in that frame; the
similarity that maps them onto the board's printed coordinates (Umeyama) gives the scale
and puts the sheet, and so the floor, at Z = 0. OpenCV detects the markers.

The board alone also gives the cameras (:func:`board_cameras`): its marker corners are a
calibration target, so OpenCV's planar calibration (one focal length per photo size, from the
prior, and every view's pose, jointly refined) places each photo that sees enough markers
in the board frame directly. That needs no TOC at all, so it works however coarse the
predictions are.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from foot.board import Board, Sheet
from foot.geometry.camera import Camera, intrinsics

from reconstruct.filters import reprojection_filter
from reconstruct.similarity import umeyama
from reconstruct.triangulate import reprojection_errors, triangulate


class BoardError(ValueError):
    """The board was not found well enough to fix the scale (the message says why)."""


@dataclass(frozen=True)
class BoardFit:
    """A similarity ``X_board = scale * R @ X + t`` from the recovered frame to the board's,
    with the corners it rests on: ``corners`` triangulated ones, ``rms_mm`` their residual
    after the fit (millimetres on the board)."""

    scale: float
    R: np.ndarray
    t: np.ndarray
    corners: int
    rms_mm: float

    def apply(self, X: np.ndarray) -> np.ndarray:
        """(N, 3) recovered-frame points -> board frame (metres, sheet at Z = 0)."""
        return self.scale * np.asarray(X, float) @ self.R.T + self.t


def detect_markers(image: np.ndarray, board: Board) -> dict[int, np.ndarray]:
    """Markers of ``board`` in an image ((H, W) grey or (H, W, 3) RGB, uint8): id -> (4, 2)
    corner pixels (pixel centres at +0.5, the project's convention), sub-pixel refined."""
    grey = image if image.ndim == 2 else cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2GRAY)
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    detector = cv2.aruco.ArucoDetector(
        cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, board.dictionary)), params)
    corners, ids, _ = detector.detectMarkers(np.ascontiguousarray(grey, np.uint8))
    known = set(board.ids.tolist())
    out = {}
    for c, i in zip(corners, [] if ids is None else ids.ravel()):
        if int(i) in known:
            out[int(i)] = c.reshape(4, 2).astype(np.float64) + 0.5  # OpenCV: centres at integers
    return out


def fit_board(cameras: list[Camera], detections: list[dict[int, np.ndarray]], board: Board | Sheet,
              min_markers: int = 3) -> BoardFit:
    """The similarity onto the board from per-photo detections (one dict per camera); a
    plain :class:`foot.board.Sheet` is one four-cornered marker (id 0).

    Raises:
        BoardError: fewer than ``min_markers`` markers seen in two or more photos.
    """
    ids = sorted({i for d in detections for i in d})
    seen = {i: [k for k, d in enumerate(detections) if i in d] for i in ids}
    ids = [i for i in ids if len(seen[i]) >= 2]
    if len(ids) < min_markers:
        raise BoardError(f"board {board.name}: {len(ids)} markers seen in two or more photos, "
                         f"need {min_markers} (is the sheet in view, flat and lit?)")
    uv = np.full((len(ids) * 4, len(cameras), 2), np.nan)
    valid = np.zeros((len(ids) * 4, len(cameras)), bool)
    for m, i in enumerate(ids):
        for k in seen[i]:
            uv[4 * m:4 * m + 4, k] = detections[k][i]
            valid[4 * m:4 * m + 4, k] = True
    X = triangulate(uv, valid, cameras, 2)
    err = reprojection_errors(X, uv, valid, cameras)
    B = board.corners()[ids].reshape(-1, 3)
    keep = reprojection_filter(err, 3.0)  # drops a corner the views disagree on (bad detection)
    if keep.sum() < 4 * min_markers:
        raise BoardError(f"board {board.name}: only {int(keep.sum())} marker corners agree "
                         f"between photos")
    s, R, t = umeyama(X[keep], B[keep])
    res = np.linalg.norm(s * X[keep] @ R.T + t - B[keep], axis=1)
    return BoardFit(s, R, t, int(keep.sum()), float(np.sqrt(np.mean(res ** 2)) * 1e3))


@dataclass(frozen=True)
class BoardCameras:
    """Cameras posed from the board (board frame: metres, sheet at Z = 0), the views that
    saw too few markers, and the calibration's RMS reprojection error (pixels); a plain
    sheet's views whose quarter turn is in doubt (among ``unposed``) with the cameras of each
    way they may be turned (``undecided``: name -> two to four cameras, a quarter turn apart
    or a half)."""

    cameras: list[Camera]
    unposed: list[str]
    rms_px: float
    undecided: dict[str, list[Camera]] = field(default_factory=dict)


def board_cameras(sizes: list[tuple[str, int, int]], detections: list[dict[int, np.ndarray]],
                  board: Board | Sheet, focal_px: list[float], min_markers: int = 4,
                  max_rms_px: float = 2.0) -> BoardCameras:
    """Every view's camera from its marker corners (planar calibration, no TOC needed).

    ``sizes``: (name, width, height) per view; ``detections``: :func:`detect_markers` per
    view; ``focal_px``: prior focal length per view (pixels). Views of one size share one
    focal length, refined with their poses; the principal point stays at the image centre
    and the lens is taken as distortion-free. Views with fewer than ``min_markers`` markers,
    or whose corners reproject worse than ``max_rms_px`` (RMS, pixels: a misdetection) after
    the fit, are left out (named in ``unposed``) and the rest refitted.

    Raises:
        BoardError: fewer than two views see ``min_markers`` markers, or fewer than two are
        left after the reprojection check.
    """
    corners = board.corners()
    use = [k for k, d in enumerate(detections) if len(d) >= min_markers]
    if len(use) < 2:
        raise BoardError(f"board {board.name}: only {len(use)} photos show {min_markers} or more "
                         f"markers, need 2 (is the sheet in view, flat and lit?)")
    cams: dict[int, Camera] = {}
    sq_err, n_pts = 0.0, 0
    for (w, h), group in _by_size(sizes, use).items():
        f0 = float(np.median([focal_px[k] for k in group]))
        while True:
            obj = [corners[sorted(detections[k])].reshape(-1, 3) for k in group]
            img = [np.concatenate([detections[k][i] for i in sorted(detections[k])]) for k in group]
            fitted, rms = _calibrate(obj, img, w, h, f0)
            bad = [k for k, r in zip(group, rms) if r > max_rms_px]
            if not bad or len(group) - len(bad) < 2:
                break
            group = [k for k in group if k not in bad]
        if max(rms) > max_rms_px:
            continue  # this photo size gives no consistent views
        for k, (K, R, t) in zip(group, fitted):
            cams[k] = Camera(K=K, R=R, t=t, width=w, height=h, name=sizes[k][0])
        sq_err += float(sum(r ** 2 * len(o) for r, o in zip(rms, obj)))
        n_pts += sum(len(o) for o in obj)
    if len(cams) < 2:
        raise BoardError(f"board {board.name}: the corners found in the photos do not agree on one "
                         f"camera geometry (reprojection above {max_rms_px} px): misdetected sheet?")
    unposed = [sizes[k][0] for k in range(len(sizes)) if k not in cams]
    return BoardCameras([cams[k] for k in sorted(cams)], unposed, float(np.sqrt(sq_err / n_pts)))


def _calibrate(obj: list[np.ndarray], img: list[np.ndarray], w: int, h: int, f0: float):
    """OpenCV's planar calibration of one photo size: ([(K, R, t)] per view, [RMS px] per
    view); one focal length from the prior ``f0``, principal point at the centre, no
    distortion. The project's pixel convention throughout (centres at +0.5)."""
    flags = (cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_FIX_PRINCIPAL_POINT | cv2.CALIB_FIX_ASPECT_RATIO
             | cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_K1 | cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_K3)
    obj32 = [o.astype(np.float32) for o in obj]
    img32 = [i.astype(np.float32) for i in img]
    _, K, dist, rvecs, tvecs = cv2.calibrateCamera(obj32, img32, (w, h), intrinsics(f0, w, h), np.zeros(5),
                                                   flags=flags)
    out, rms = [], []
    for o, i, r, t in zip(obj32, img, rvecs, tvecs):
        proj = cv2.projectPoints(o, r, t, K, dist)[0].reshape(-1, 2)
        rms.append(float(np.sqrt(np.mean(np.sum((proj - i) ** 2, axis=1)))))
        out.append((intrinsics(float(K[0, 0]), w, h), cv2.Rodrigues(r)[0], t.ravel()))
    return out, rms


def _by_size(sizes: list[tuple[str, int, int]], use: list[int]) -> dict[tuple[int, int], list[int]]:
    groups: dict[tuple[int, int], list[int]] = {}
    for k in use:
        groups.setdefault((sizes[k][1], sizes[k][2]), []).append(k)
    return groups

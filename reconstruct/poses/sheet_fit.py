"""Cameras from a plain sheet of paper seen in several photos, fitted to the edges each
photo shows.

A 26 cm foot on 29.7 cm of A4 hides a side of the sheet in many photos, so its four corners
are rarely all in view. Three sides of a rectangle of known size do fix a camera, though,
and photos of one size share one focal length: every photo's pose and the focal lengths are
fitted together (Levenberg-Marquardt, scipy) so that each side's sub-pixel edge points
(reconstruct.poses.sheet) lie on the projection of that side, with a robust loss. The start is
the focal length at which the photos that show all four corners see right angles (their
vanishing points; else the focal prior, and the prior again when that start leaves fewer
than two photos fitting), then each photo's pose from its corners (IPPE) and
its edges, in every cyclic order of its sides. A side whose points stay off its line after
the fit (the foot's sole or a shadow taken for an edge) is dropped; a photo whose four sides
make no rectangle (a side off that does not stand out from the others) is left out, as is
one left with fewer than three sides, fitting worse than ``max_rms_px``, or whose camera the
fit pins down worse than ``max_std_mm`` (three sides seen head-on); each is named.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from foot.board import Sheet
from foot.geometry.camera import Camera, intrinsics

from reconstruct.poses.config import PoseConfig
from reconstruct.poses.scale import BoardCameras, BoardError, _by_size
from reconstruct.poses.sheet import SheetSighting
from reconstruct.poses.sheet_edges import centre_sigma, fit_poses, rms, rotation, seen, side_residuals


@dataclass(frozen=True)
class FootCue:
    """Which way the foot on the sheet points in one photo (the sheet's +X runs heel to toe):
    ``ends`` the image points (pixels) of heel and toe, when both are seen; else
    ``mean_x`` the mean TOC x of the foot seen (a photo from behind sees the heel, x near 0,
    so it was taken from the sheet's -X side)."""

    ends: tuple[np.ndarray, np.ndarray] | None
    mean_x: float

    def toward_x(self, f: float, pose, w: int, h: int) -> float:
        """How well a camera pose (rvec, tvec: sheet -> camera) agrees with the cue, in
        [-1, 1]: the cosine between the heel -> toe direction cast onto the sheet and +X;
        without the ends, how far the camera stands on the side of the foot it sees."""
        R = rotation(pose[0])
        centre = -R.T @ pose[1]
        if self.ends is None:
            return float((self.mean_x - 0.5) * centre[0] / (np.linalg.norm(centre[:2]) + 1e-12))
        ends = []
        for uv in self.ends:
            ray = R.T @ np.array([(uv[0] - w / 2.0) / f, (uv[1] - h / 2.0) / f, 1.0])
            ends.append(centre + (-centre[2] / ray[2]) * ray)
        d = (ends[1] - ends[0])[:2]
        return float(d[0] / (np.linalg.norm(d) + 1e-12))


def sheet_cameras(sizes: list[tuple[str, int, int]], sightings: list[SheetSighting | None],
                  cues: list[FootCue | None], sheet: Sheet, focal_px: list[float],
                  max_rms_px: float = 2.0, side_px: float = 2.0,
                  max_std_mm: float = PoseConfig.sheet_max_std_mm,
                  cue_margin: float = PoseConfig.sheet_cue_margin,
                  four_side: tuple[float, float] = (PoseConfig.sheet_four_side_px,
                                                    PoseConfig.sheet_false_side_ratio)) -> BoardCameras:
    """Every view's camera (sheet frame: metres, sheet at Z = 0) from the sheet's edges.

    ``sizes``: (name, width, height) per view; ``sightings``: per view, the sheet
    (:func:`reconstruct.poses.sheet.find_sheet`) or None; ``cues``: per view, which way the foot
    on the sheet points (:class:`FootCue`), which turns the sheet so its +X points heel to
    toe (a rectangle fits the same turned by 180 deg), or None; ``focal_px``: prior focal length
    per view (pixels). The principal point stays at the image centre and the lens is taken
    as distortion-free. ``side_px``: a side whose points lie farther than this from its
    fitted line (median) is dropped; ``four_side``: (pixels, ratio) the same for a view showing
    four sides: the side off by more than those pixels is dropped when it stands out by that
    ratio, else the view is left out (:attr:`PoseConfig.sheet_four_side_px`,
    :attr:`PoseConfig.sheet_false_side_ratio`); ``max_std_mm``: a view whose camera centre the fit
    leaves more uncertain than this (one sigma, from the residuals and the Jacobian: three
    sides seen nearly head-on pin a camera down poorly) is left out; ``cue_margin``: see
    :attr:`reconstruct.poses.config.PoseConfig.sheet_cue_margin`.

    Raises:
        BoardError: fewer than two views show three sides that fit one geometry.
    """
    use = [k for k, s in enumerate(sightings) if s is not None and s.seen >= 3 and cues[k] is not None]
    if len(use) < 2:
        raise BoardError(f"sheet {sheet.name}: only {len(use)} photos show three or more of its sides "
                         f"and the foot, need 2 (is the whole sheet in view, flat and lit?)")
    corners = sheet.corners()[0]
    cams: dict[int, Camera] = {}
    undecided: dict[str, list[Camera]] = {}
    sq_err, n_pts = 0.0, 0
    for (w, h), members in _by_size(sizes, use).items():
        prior = float(np.median([focal_px[k] for k in members]))
        fit_limits = (max_rms_px, cue_margin, side_px, four_side, 1e-3 * max_std_mm)
        start = _start_focal([sightings[k] for k in members], w, h, prior)
        f, group, poses, edges = _fit_size(start, members, sightings, cues, corners, w, h, fit_limits)
        if len(group) < 2 and start != prior:  # the vanishing points misled it (s7030: 240-420 px for 500)
            f, group, poses, edges = _fit_size(prior, members, sightings, cues, corners, w, h, fit_limits)
        if len(group) < 2:
            continue  # this photo size gives no consistent views
        for k in group:
            cams[k] = _camera(f, poses[k], w, h, sizes[k][0])
            r = seen(side_residuals(f, poses[k], edges[k], corners, w, h))
            sq_err, n_pts = sq_err + float(r @ r), n_pts + len(r)
        limits = (max_rms_px, cue_margin, side_px, 1e-3 * max_std_mm)
        for k in sorted(set(members) - set(group)):
            ways = _quarter_ways(f, sightings[k], cues[k], corners, w, h, limits)
            if ways is not None:
                undecided[sizes[k][0]] = [_camera(f, pose, w, h, sizes[k][0]) for _, pose in ways]
    if len(cams) < 2:
        raise BoardError(f"sheet {sheet.name}: the edges found in the photos do not agree on one camera "
                         f"geometry (RMS above {max_rms_px} px): misdetected sheet?")
    unposed = [sizes[k][0] for k in range(len(sizes)) if k not in cams]
    return BoardCameras([cams[k] for k in sorted(cams)], unposed, float(np.sqrt(sq_err / n_pts)), undecided)


def _camera(f: float, pose, w: int, h: int, name: str) -> Camera:
    """The camera of a fitted pose (rvec, tvec: sheet -> camera) at focal length ``f``."""
    return Camera(K=intrinsics(f, w, h), R=rotation(pose[0]), t=pose[1], width=w, height=h, name=name)


def _fit_size(f: float, members: list[int], sightings: list, cues: list, corners: np.ndarray, w: int, h: int,
              limits: tuple) -> tuple[float, list[int], dict, dict]:
    """The views of one photo size fitted from the start focal length ``f``: each turned
    (:func:`_orient_all`), the focal length refined on them all and each turned again with
    it, then fitted together (:func:`_fit_group`). ``limits``: max RMS px, cue margin, side
    px, (four-side px, ratio), centre sigma m. Returns (focal, views kept, poses, edges)."""
    max_rms_px, cue_margin, side_px, four_side, max_std_m = limits
    edges, poses = _orient_all(f, members, sightings, cues, corners, w, h, (max_rms_px, cue_margin))
    if len(poses) >= 2:
        f, _ = fit_poses(f, list(poses.values()), list(edges.values()), corners, w, h)
        edges, poses = _orient_all(f, members, sightings, cues, corners, w, h, (max_rms_px, cue_margin))
    f, group = _fit_group(f, sorted(poses), poses, edges, corners, w, h, (max_rms_px, side_px, four_side, max_std_m))
    return f, group, poses, edges


def _fit_group(f: float, group: list[int], poses: dict, edges: dict, corners: np.ndarray, w: int, h: int,
               limits: tuple) -> tuple[float, list[int]]:
    """Joint fit of one photo size (``poses`` and ``edges`` updated in place), dropping the
    sides off their line and the views that fit badly, show four sides that make no rectangle
    (:func:`_off_sides`), keep fewer than three sides or whose centre is too uncertain
    (``limits``: RMS px, side px, (four-side px, ratio), centre sigma m), until none is
    dropped. Returns (focal, views kept)."""
    max_rms_px, side_px, four_side, max_std_m = limits
    while len(group) >= 2:
        f, fitted = fit_poses(f, [poses[k] for k in group], [edges[k] for k in group], corners, w, h)
        poses.update(zip(group, fitted))
        res = {k: side_residuals(f, poses[k], edges[k], corners, w, h) for k in group}
        off = {k: _off_sides(res[k], side_px, four_side) for k in group}
        no_rectangle = [k for k in group if off[k] is None]
        if no_rectangle:  # the fit spread a false side's error: which one it is cannot be told
            group = [k for k in group if k not in no_rectangle]
            continue
        bad_sides = [(k, i) for k in group for i in off[k]]
        for k, i in bad_sides:
            edges[k][i] = None
        changed = {k for k, _ in bad_sides}  # judged again once refitted without those sides
        bad = [k for k in group if sum(e is not None for e in edges[k]) < 3 or k not in changed and (
               rms(res[k]) > max_rms_px or centre_sigma(f, poses[k], edges[k], corners, w, h) > max_std_m)]
        if not bad and not bad_sides:
            break
        group = [k for k in group if k not in bad]
    return f, group


def _off_sides(res: list, side_px: float, four_side: tuple[float, float]) -> list[int] | None:
    """The sides (:func:`side_residuals`) to drop: those whose points lie farther than
    ``side_px`` (median) from their projected line. With all four sides seen (``four_side``:
    pixels, ratio) a side farther than ``four_side[0]`` is dropped when its distance is at
    least ``four_side[1]`` times every other side's; when the worst one does not stand out so,
    the fit has spread a false side's error and the view's sides make no rectangle: None."""
    dist = [None if e is None else float(np.median(np.abs(e))) for e in res]
    if any(d is None for d in dist):
        return [i for i, d in enumerate(dist) if d is not None and d > side_px]
    order = np.argsort(dist)[::-1]
    worst, second = dist[order[0]], dist[order[1]]
    if worst <= four_side[0]:
        return []
    return [int(order[0])] if worst >= four_side[1] * second else None



def _orient_all(f: float, group: list[int], sightings: list, cues: list, corners: np.ndarray, w: int, h: int,
                limits: tuple[float, float]) -> tuple[dict, dict]:
    """:func:`_orient` every view of ``group`` (``limits``: its max_px and margin): ({view:
    edges}, {view: pose}) of those it turns."""
    edges, poses = {}, {}
    for k in group:
        oriented = _orient(f, sightings[k], cues[k], corners, w, h, *limits)
        if oriented is not None:
            edges[k], poses[k] = oriented
    return edges, poses


def _start_focal(sightings: list[SheetSighting], w: int, h: int, f0: float) -> float:
    """The median of the focal lengths at which each view that shows all four corners sees
    the sheet's sides at right angles (their vanishing points, principal point at the
    centre), or ``f0`` when none gives one within a factor 3 of it."""
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32)
    found = []
    for s in sightings:
        if s.corners is None:
            continue
        H = cv2.getPerspectiveTransform(square, (s.corners - [w / 2.0, h / 2.0]).astype(np.float32))
        h1, h2 = H[:, 0], H[:, 1]
        f2 = -(h1[0] * h2[0] + h1[1] * h2[1]) / (h1[2] * h2[2]) if abs(h1[2] * h2[2]) > 1e-12 else -1.0
        if f0 / 3 < np.sqrt(max(f2, 0.0)) < 3 * f0:
            found.append(float(np.sqrt(f2)))
    return float(np.median(found)) if found else f0


def _orient(f: float, sighting: SheetSighting, cue: FootCue, corners: np.ndarray, w: int, h: int,
            max_px: float, margin: float = PoseConfig.sheet_cue_margin):
    """(edges, pose) of one view with the focal length held: every cyclic order of its
    sides is fitted (:func:`_tries`). With four sides seen the long
    and short ones go where they fit best (median residual) and, of the two turns that fit
    alike (a rectangle turned by 180 deg), the one that puts the toes towards +X is kept;
    with three the orders of one parity may fit clearly better (:func:`_fitting_parity`),
    and the toes must then agree (else None); when the fit cannot tell, the toes alone
    decide, and a view whose cue favours its best order over the best quarter-turned one by
    less than ``margin`` (of the cosine :meth:`FootCue.toward_x`) is not turned at all (None:
    :func:`_quarter_ways` gives it each way). No side is dropped here: the focal
    length is not refined yet (:func:`_fit_group` drops them). None when no order fits
    within ``max_px`` (median)."""
    tries = _tries(f, sighting, corners, w, h, max_px)
    if not tries:
        return None
    fits = _fitting_parity(tries, sighting.seen == 4)
    toward = [cue.toward_x(f, t[3], w, h) for t in tries]
    best = int(np.argmax(toward))
    turned = [c for t, c in zip(tries, toward) if t[1] % 2 != tries[best][1] % 2]
    if fits is not None and tries[best][1] % 2 != fits:
        return None  # the sides' fit and the foot disagree on the quarter turn: left out
    if fits is None and turned and toward[best] - max(turned) < margin:
        return None  # the foot does not tell the quarter turns apart: left out
    _, _, edges, pose = tries[best]
    return edges, pose


def _tries(f: float, sighting: SheetSighting, corners: np.ndarray, w: int, h: int, max_px: float) -> list:
    """(median residual px, order, edges, pose) of each cyclic order of a view's sides that
    fits within ``max_px`` in front of the camera (IPPE on its corners, then its edges, the
    focal length held), best first."""
    K = intrinsics(f, w, h)  # with the project's pixels on both sides no half-pixel shift enters
    tries = []
    for k in range(4):
        edges = list(sighting.edges[k:] + sighting.edges[:k])
        img = np.roll(sighting.quad, -k, axis=0)
        ok, rvec, tvec = cv2.solvePnP(corners, img, K, np.zeros(5), flags=cv2.SOLVEPNP_IPPE)
        if not ok or not np.all(np.isfinite(rvec)) or not np.all(np.isfinite(tvec)):
            continue  # IPPE says ok with NaNs for some quadrilaterals no plane's projection makes
        _, (pose,) = fit_poses(f, [(rvec.ravel(), tvec.ravel())], [edges], corners, w, h, focal=False)
        spread = float(np.median(np.abs(seen(side_residuals(f, pose, edges, corners, w, h)))))
        if spread <= max_px and pose[1][2] > 0:
            tries.append((spread, k, edges, pose))
    return sorted(tries, key=lambda t: t[0])


def _quarter_ways(f: float, sighting: SheetSighting, cue: FootCue, corners: np.ndarray, w: int, h: int,
                  limits: tuple) -> list | None:
    """The ways (edges, pose) a three-sided view may fit the sheet when its quarter turn is in
    doubt (:func:`_orient` left it out for ``limits``' cue margin): per parity of the sides'
    order, the turn the foot cue favours, or both half turns when the cue tells them apart by
    less than the margin too; each fitted alone with the focal length held, its off sides
    dropped, and kept within ``limits`` (max RMS px, cue margin, side px, centre sigma m).
    None when the view is out for another reason or a way does not hold."""
    max_rms_px, margin, side_px, max_std_m = limits
    tries = _tries(f, sighting, corners, w, h, max_rms_px)
    if sighting.seen != 3 or not tries or _fitting_parity(tries, False) is not None:
        return None
    toward = [cue.toward_x(f, t[3], w, h) for t in tries]
    ways, best = [], []
    for parity in (0, 1):
        mine = sorted((j for j, t in enumerate(tries) if t[1] % 2 == parity), key=lambda j: -toward[j])
        if not mine:
            return None
        best.append(toward[mine[0]])
        sure = len(mine) == 1 or toward[mine[0]] - toward[mine[1]] >= margin
        ways += [tries[j] for j in (mine[:1] if sure else mine[:2])]
    if abs(best[0] - best[1]) >= margin:
        return None  # the cue decides: _orient did not leave it out for the quarter turn
    held = [_alone(f, list(t[2]), t[3], corners, w, h, (max_rms_px, side_px, max_std_m)) for t in ways]
    return held if all(x is not None for x in held) else None


def _alone(f: float, edges: list, pose, corners: np.ndarray, w: int, h: int, limits: tuple):
    """(edges, pose) of one view fitted alone (focal held) without its sides off their line,
    or None when fewer than three sides stay, it fits worse than the RMS or its centre is
    more uncertain than ``limits`` (max RMS px, side px, centre sigma m) allow."""
    max_rms_px, side_px, max_std_m = limits
    for _ in range(2):
        _, (pose,) = fit_poses(f, [pose], [edges], corners, w, h, focal=False)
        off = _off_sides(side_residuals(f, pose, edges, corners, w, h), side_px, (side_px, np.inf))  # three sides
        edges = [None if i in off else e for i, e in enumerate(edges)]
    if sum(e is not None for e in edges) < 3 or rms(side_residuals(f, pose, edges, corners, w, h)) > max_rms_px:
        return None
    return (edges, pose) if centre_sigma(f, pose, edges, corners, w, h) <= max_std_m else None


def _fitting_parity(tries: list, four_sides: bool, ratio: float = 1.5) -> int | None:
    """The parity (0 or 1) of the cyclic orders whose fit tells the long sides from the
    short: with four sides the better one; with three, only when the other parity fits at
    least ``ratio`` times worse (median residual; perspective shows the aspect); else None.
    ``tries``: (spread, order, ...) sorted by spread."""
    first = tries[0][1] % 2
    other = [t[0] for t in tries if t[1] % 2 != first]
    if four_sides or not other or other[0] >= ratio * max(tries[0][0], 1e-9):
        return first
    return None

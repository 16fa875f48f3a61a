"""Tunables of the pose step (``python -m reconstruct.poses``): the cameras of photos without
calibration, from TOC matches or from a board or sheet in view, and the sheet finder's.

Units as named: pixels of the photo, metres, degrees, TOC units.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from reconstruct.config import MatchConfig


@dataclass(frozen=True)
class AgreeConfig:
    """Which cameras posed from a plain sheet agree (:mod:`reconstruct.poses.consensus`): each
    pair sharing TOC matches triangulates them from those two cameras alone."""

    min_shared: int = 30
    """Matches a pair must share to vote."""
    margin_m: float = 0.15
    """The foot stands on the sheet: its points lie over the sheet's rectangle grown by this
    (metres) and at most a fifth of it below the floor ..."""
    top_m: float = 0.3
    """... and at most this high above the floor (metres; the template's cut is about 0.14)."""
    agree_share: float = 0.5
    """A pair agrees when at least this share of its points lies in that box (right pairs of
    photos_unseen s7007 and s7008: all of them; wrong ones of s7006: none) ..."""
    max_px: float = 20.0
    """... and their median reprojection error (the worse of the two photos) is at most this
    (pixels; right pairs there: 1-11)."""


@dataclass(frozen=True)
class PoseConfig:
    """Camera poses from TOC matches (reconstruct.poses), for photos without calibration."""

    match: MatchConfig = field(default_factory=lambda: MatchConfig(n_samples=1500, visibility_cos=-1.0))
    """TOC matching; without cameras every sample is looked up in every view."""
    focal_ratio: float = 0.8
    """Prior focal length / long image side when the photo has no EXIF focal length (a
    phone's main camera: 26 mm equivalent on a 36 mm frame is about 0.75-0.8)."""
    refine_focal: bool = True
    """Refine each view's focal length in bundle adjustment."""
    min_matches: int = 30
    """Matches a pair of views needs to be used."""
    min_views: int = 3
    """Registered views needed (fewer is an error that names the photos left out)."""
    max_reproj_px: float = 3.0
    """Tracks used for the floor frame must reproject within this in every view."""
    threads: int = 2
    """Threads of COLMAP's mapper."""
    heading_reproj_px: float = 20.0
    """With cameras from a board, the TOC tracks that give the foot's heading (and side)
    must reproject within this: a coarse TOC is enough for a direction."""
    board_max_rms_mm: float = 1.0
    """poses_from=auto: cameras from TOC matches are kept when the board's corners,
    triangulated with them, fit the printed board within this RMS (mm); else the cameras
    come from the board alone."""
    board_min_markers: int = 4
    """Markers a photo must show to be posed from the board (``poses_from=board``)."""
    sheet_max_std_mm: float = 2.0
    """A photo posed from a plain sheet's sides whose camera centre the fit leaves more
    uncertain than this (one sigma, mm, from the edge points' scatter; three sides seen
    head-on) is left out. The scatter is the points' and not the edges' (an edge found 0.3 px
    off moves all its points alike), so a camera ends with several times the sigma as its error (median
    3x): on photos_unseen's 165 sheet cameras (photo_v16, pu8 / pu9 scenes) 5 mm kept 10
    cameras more than 5 mm off and left out 1 within it, 2 mm keeps 4 and leaves out 3 (5.0
    until 2026-12-25). Lower still leaves out more right ones, and a reconstruction needs the
    views (on the Blender A4 scene leaving out one 9 mm-off view cost 12 % chamfer)."""
    sheet_four_side_px: float = 1.0
    """A photo that shows all four of the sheet's sides, fitted at the shared focal length,
    with a side's points farther than this (median, pixels) from its projected line loses
    that side when it stands out (``sheet_false_side_ratio``), else the photo is left out:
    the fit can spread a false side's error (the foot's or the leg's outline taken for the
    hidden side) over the true sides, and then which one is false cannot be told. On
    photos_unseen's 120 four-sided views whose sides all lay within 0.7 px of the true ones
    the worst side fitted within 0.46 px; the three with a false side fitted at 1.45-4.1 px
    with another side over 1 px (s7023, a Letter sheet on pale concrete: a camera 10 deg off
    where kept)."""
    sheet_false_side_ratio: float = 2.0
    """... stands out: its distance is at least this many times every other side's (a side
    found 25 px off is fitted at about 2.5 px, the others within 1)."""
    sheet_cue_margin: float = 0.25
    """A photo that shows three of the sheet's sides fits it turned by a quarter (long sides
    for short) as well as upright; the foot's heel-to-toe direction decides. When the best
    turn beats the best quarter-turned one by less than this (difference of the cosines
    between the foot's direction and the sheet's +X), the photo is left out rather than risk
    a camera turned 90 deg (photos_unseen: two views of 53 had been)."""
    quarter_margin: float = 0.1
    """A photo left out for its quarter turn (``sheet_cue_margin``) is posed the way whose
    projection of the hull the posed cameras carve fits its mask better by more than this
    (IoU; and by at least ``min_silhouette_iou``; ``reconstruct.poses.flip.choose_quarters``).
    On the photos benchmark's runs (photo_v16, seeds 7000-7035) 5 such photos: the right way
    won by 0.15-0.29 every time (s7006 and s7030 had been left with 3 posed photos)."""
    flip_margin: float = 0.1
    """A camera posed from a plain sheet is turned 180 deg about the sheet's centre when the
    foot's visual hull from the other photos fits its mask better that way by more than this
    (IoU; ``reconstruct.poses.flip``): the foot's TOC had read the heel as the toes. On exact
    masks of a FIND foot the right way round wins by 0.19-0.39."""
    min_hull_iou: float = 0.6
    """The half-turn check and :attr:`min_silhouette_iou` act only when the photos' masks fit
    the visual hull of the others at least this well as posed (median IoU): masks that spill
    onto the paper or miss the toes carve no foot to judge by (photos_unseen s7004 with the
    shipped predictor: 0.55, and turning by them had turned 4 of 8 right cameras)."""
    min_silhouette_iou: float = 0.4
    """A camera posed from a plain sheet whose mask fits the other photos' visual hull worse
    than this either way round (IoU) is left out: its mask or its sheet is wrong (predicted
    masks of posed views fit at 0.6-0.85; photos_unseen s7001's view 0007 from behind, 180 deg
    off, at 0.16)."""
    foot_length_m: tuple[float, float] = (0.10, 0.40)
    """Cameras from a board or sheet are refused when the FIND foot fitted to the TOC
    tracks triangulated with them is shorter or longer than this (metres; children's EU 16 to
    beyond EU 52 is about 0.10-0.34): the board was found wrong in too many photos
    (photos_unseen s7006, a Letter sheet on a pale floor, had given a foot 2.3 m long and a
    mesh 97 mm from the truth, with no warning)."""
    agree: AgreeConfig = field(default_factory=AgreeConfig)
    """Cameras from a plain sheet are kept when the pairs they form that agree outnumber those
    that do not (after the half-turn check); the others are left out."""
    side_min_prob: float = 0.7
    """A source of the side (reconstruct.poses.side: first the TOC maps' orientation, the share of
    foot pixels of all photos voting left, then the predictor's footedness head, the
    ``left`` maps averaged over the foot pixels) names the foot when the side it favours has
    at least this share or probability; below it for both, the side is the one whose
    mirrored mean FIND foot fits the TOC tracks better."""


@dataclass(frozen=True)
class SheetConfig:
    """Tunables of :func:`reconstruct.poses.sheet.find_sheet` (pixels of the photo unless stated)."""

    min_area: float = 0.02
    """Smallest sheet, as a fraction of the photo's area."""
    texture: float = 4.0
    """Weight of the local colour spread against whiteness (paper is plain, floors are not)."""
    profile_px: float = 6.0
    """Length of the whiteness profile sampled across an edge on the paper's side (twice
    that off the paper)."""
    samples: int = 80
    """Profiles per edge (spread over its middle 80 %)."""
    min_contrast: float = 0.1
    """Colour distance (RGB in 0..1) from the paper to the floor a profile needs to count."""
    min_seen: float = 0.15
    """Fraction of an edge that must show paper against floor (a hidden edge is no edge)."""
    same_paper: float = 0.85
    """A bright region bordering the foot is paper when its median :func:`paper_score` is at
    least this fraction of the best one's (a distant, glossy floor is plain too, but duller)."""
    foot_gap: float = 0.015
    """The paper's outline this close to the foot (fraction of the photo's diagonal) is the
    foot's, not an edge of the sheet."""
    min_side: float = 0.03
    """Shortest straight piece of outline that counts as (part of) a side (fraction of the
    photo's diagonal)."""
    straight_px: float = 1.5
    """How far a straight piece of outline may stray from its line."""
    collinear_deg: float = 4.0
    """Pieces turned less than this (and on one line) are one side."""
    beyond: float = 0.01
    """A side with more than this fraction of the paper beyond it is no side of the sheet."""
    side_turn_deg: float = 30.0
    """Sides face at least this far apart (else the weaker one is no side)."""
    trim_px: float = 0.75
    """Edge points farther than this (or three robust sigmas, if more) from the fitted line
    are dropped, and the line refitted."""
    run_gap: int = 3
    """Profiles in a row without an edge point that break a side's points into runs ..."""
    min_run: int = 6
    """... and the fewest points a run keeps (fewer are strays, dropped)."""
    paper_inside: float = 0.9
    """A sheet found among the bright pixels replaces the one found among the pixels the
    predictor calls paper (a piece of it, cut off by the foot or the leg) only when its
    outline holds at least this fraction of those pixels ..."""
    paper_fill: float = 0.5
    """... and they and the foot fill at least this fraction of its outline (a pale floor
    joined to the paper outlines far more than the sheet)."""

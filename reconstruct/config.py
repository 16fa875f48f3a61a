"""Frozen hyperparameters of the reconstruction stages.

Every result folder stores the exact values used (``config.json``); units are metres,
pixels and TOC units (the template bounding box normalised to [0, 1]^3) as named.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

from foot.config import from_dict, to_dict


@dataclass(frozen=True)
class MatchConfig:
    """TOC matching across views (FOCUS-SfM, paper section 3.4)."""

    n_samples: int = 3000
    """P: pixels sampled per view inside the (eroded) foot mask."""
    max_total: int = 30000
    """Cap on the samples of all views together (P is lowered to max_total / V for many
    views, keeping the cloud's density and the cost near-linear in V); 0 = no cap. 30,000
    over 15 views meshes as well as 45,000 (0.70 vs 0.70 mm on an out-of-model foot) in
    two thirds of the time."""
    mask_threshold: float = 0.5
    """A pixel is foot when its mask value (coverage or probability) is >= this."""
    erode: int = 1
    """Pixels of mask erosion: boundary pixels are neither sampled nor matched."""
    max_toc_dist: float = 0.002
    """Accept a match when its TOC distance (Euclidean, TOC units) is below this."""
    subpixel: str = "exact"
    """Sub-pixel refinement on the bilinear interpolant of the 3x3 neighbourhood:
    'grid' (the paper: x``upsample`` grid search), 'exact' (its continuous minimiser, the
    limit of ever finer grids, faster) or 'none' (pixel centres)."""
    upsample: int = 8
    """Upsampling factor of the 3x3 neighbourhood for subpixel='grid' (step 1/upsample px)."""
    prefilter: float = 3.0
    """Only refine candidates whose pixel-centre TOC distance is below prefilter * max_toc_dist."""
    visibility_cos: float = 0.0
    """Look a sample up only in views whose camera its normal faces: cosine between the
    normal and the direction to the camera (from the scene centre) above this; -1 = all views."""
    threads: int = 2
    """Threads matching into different views at once (the heavy numpy and KD-tree calls
    release the GIL)."""
    max_std: float = 0.0
    """With predictions: drop samples whose mean TOC std exceeds this (0 = keep all)."""
    smooth_target: float = 0.0015
    """With a declared TOC std (predictions), each view's TOC map is smoothed before matching
    (inverse-variance weighted Gaussian inside the mask) with the width that would bring
    independent per-pixel noise of the view's median std down to this (TOC units); 0 = off.
    Oracle maps (no std) are never smoothed."""
    smooth_max_px: float = 2.0
    """Largest Gaussian sigma of that smoothing (pixels): wider blurs the TOC's own shape."""
    noisy_toc_dist: float = 0.004
    """Match acceptance (TOC units) for views with a declared std, in place of max_toc_dist
    (two noisy TOCs of the same point differ by more than an exact label's 0.002)."""


@dataclass(frozen=True)
class SfmConfig:
    """FOCUS-SfM: triangulation, filtering, normals, screened Poisson."""

    match: MatchConfig = field(default_factory=MatchConfig)
    min_views: int = 2
    """A track needs this many views (the sampled one included) to be triangulated."""
    min_points: int = 300
    """Fewer oriented points than this (the views' cameras or predictions disagree) make no
    SfM surface: FOCUS-SfM is left out with a warning and the hybrid is FOCUS-O's mesh (alone
    it is an error)."""
    refine_iters: int = 1
    """Gauss-Newton steps on the reprojection error after the linear DLT (0 = DLT only)."""
    weighted_triangulation: bool = False
    """With a declared TOC std, weight each observation by its inverse variance in those
    steps. Off: measured worse (0.096 vs 0.089 mm under heteroscedastic noise), since a
    track's views share the sampled pixel's TOC error and its own pixel is exact."""
    max_reproj_px: float = 3.0
    """Reprojection filter: drop points whose reprojection error exceeds this (px)."""
    reproj_stat: str = "max"
    """Which error of a track's views the filter compares: 'max' (the worst view) or 'mean'
    (the paper's; lets a track with one bad view through)."""
    floor_tol: float = 0.001
    """Below-floor filter: drop points with Z < -floor_tol (metres)."""
    outlier_k: int = 16
    """Statistical outlier removal: neighbours per point."""
    outlier_std: float = 2.5
    """Drop points whose mean neighbour distance exceeds mean + outlier_std * std."""
    aggregate_normals: bool = True
    """Average the unit normals of all views of a track (world frame); else the sampled view's."""
    poisson_depth: int = 7
    """Octree depth of screened Poisson reconstruction (7: cells of 2.4 mm over a 30 cm foot
    box; 8 costs twice the time for 0.02 mm of chamfer on 15-view scenes)."""
    poisson_full_depth: int = 3
    """Depth up to which the octree is complete (pymeshlab's default 5 costs a third more)."""
    poisson_iters: int = 4
    """Gauss-Seidel relaxations per octree level (pymeshlab's default 8; 4 loses nothing
    measurable on our clouds)."""
    poisson_point_weight: float = 4.0
    """Screening weight (0 = unscreened, as the reference code)."""
    poisson_samples_per_node: float = 4.0
    """Minimum points per octree node (pymeshlab's default 1.5 costs 1.7x the CPU for the
    same accuracy on our 15-view clouds, and meshes twice as large)."""
    poisson_threads: int = 1
    """OpenMP threads for Poisson (busy-waits badly on a loaded 2-core machine)."""
    crop_margin: float = 0.001
    """Crop the surface to the points' bounding box grown by this (metres)."""
    height_range: tuple[float, float] = (0.0, 0.15)
    """Keep the surface within this Z interval (metres)."""
    sole: str = "find"
    """Sole completion, the underside no camera sees: 'find' (the fitted FIND surface, deformed
    to meet the SfM points along the seam and the floor: reconstruct.sole_model; SfM then runs
    the FOCUS-O fit too, about 2 s, and falls back to 'flat' when no foot model is given),
    'flat' (the visual hull's underside from the masks, flat at Z = 0 where no view sees under
    the foot: reconstruct.sole) or 'none'. Either joins the points before Poisson where no SfM
    point is near, and the surface is clamped to the floor (the foot stands on Z = 0).
    ``true`` / ``false`` read as 'flat' / 'none'."""
    sole_height: float = 0.02
    """Sole completion: columns are searched up to this height (metres); SfM points below it
    span the grid."""
    sole_spacing: float = 0.0015
    """Sole completion: spacing of the floor grid (metres)."""
    sole_step: float = 0.001
    """Sole completion: vertical step of the column search (metres)."""
    sole_votes: int = 2
    """Sole completion: a point is empty space when this many views see it off the mask (2:
    one view where the leg or trouser hides the foot does not carve it away)."""
    sole_keep: float = 0.002
    """Sole completion: underside points within this of an SfM point are left out (metres)."""
    sole_model_height: float = 0.04
    """sole='find': unseen faces of the deformed model below this height (metres) are the sole."""
    sole_contact: float = 0.003
    """sole='find': unseen model vertices that end within this of the floor (metres), under a
    column the visual hull keeps at Z = 0, are pinned onto the floor."""
    sole_trust: float = 0.001
    """sole='find': where the seam misfit interpolated under the sole (the mean distance of the
    SfM points from the model around it) exceeds this (metres), the silhouettes decide the
    underside's height: the model goes to the visual hull's underside where that is above
    ``sole_contact`` and onto the floor where it is near it; elsewhere the hull only lifts
    what lies below it."""
    sole_fit_samples: int = 100
    """sole='find' when only FOCUS-SfM runs: the fit takes this many correspondences per view
    in place of ``optim.n_samples`` (100: half the fit's time; FOCUS-O 0.037 against 0.036 mm
    on a FIND foot, 3.23 against 3.07 mm on the out-of-model foot). With FOCUS-O or the hybrid
    the fit is theirs."""
    sole_seam_dist: float = 0.01
    """sole='find': SfM points farther than this from the model's nearest vertex (metres) do
    not pin it (the leg above FIND's cut, stray points)."""
    fill_radius: float = 0.003
    """Hybrid sfm+o: model surface points farther than this from every SfM point fill the
    unobserved regions (metres)."""
    fill_misfit: float = 0.0003
    """Hybrid sfm+o: a model sample fills in only where the SfM points around it lie within
    this (metres) plus 3 times the cloud's own roughness of the model surface; elsewhere the
    sole completion fills."""
    fill_spacing: float = 0.0015
    """Hybrid sfm+o: spacing of the model surface samples (metres)."""

    def __post_init__(self):
        mode = ("flat" if self.sole else "none") if isinstance(self.sole, bool) else self.sole
        if mode not in SOLE_MODES:
            raise ValueError(f"sfm.sole: expected one of {list(SOLE_MODES)}, got {self.sole!r}")
        object.__setattr__(self, "sole", mode)


SOLE_MODES = ("find", "flat", "none")


@dataclass(frozen=True)
class OptimConfig:
    """FOCUS-O: model fitting by uncertainty-weighted reprojection error (paper section 3.5)."""

    n_samples: int = 200
    """TOC samples per view used as correspondences (200 x 15 views: 2.7 s for 0.03 mm on exact
    labels of a FIND foot; 500 costs twice the time for no gain there)."""
    max_total: int = 7500
    """Cap on the correspondences of all views together (0 = no cap)."""
    init_samples: int = 300
    """Pixels per view matched and triangulated for the similarity initialisation (when no
    SfM point cloud is at hand)."""
    solver: str = "lm"
    """'lm' (Levenberg-Marquardt, default) or 'adam' (the paper's schedule)."""
    iters_reg: int = 5
    """LM iterations of stage 1 (r, s, t)."""
    iters_all: int = 30
    """LM iterations of stage 2 (all parameters)."""
    adam_lr: float = 1e-3
    """Adam learning rate (solver='adam')."""
    adam_steps: tuple[int, int] = (500, 500)
    """Adam steps of stage 1 and stage 2 (solver='adam')."""
    uncertainty: bool = True
    """Weight residuals by Sigma_px = J Sigma_toc J^T; else unit weights."""
    toc_std_floor: float = 1e-4
    """Smallest TOC std used in Sigma_toc (TOC units), also the oracle's std."""
    px_std_floor: float = 0.25
    """Added isotropic pixel std (px) so that Sigma_px is never singular."""
    shape_reg: float = 1e-4
    """Weight of FIND's whitened shape latent's squared norm (its prior) relative to the mean
    whitened squared residual."""
    pose_reg: float = 1e-4
    """Weight of FIND's whitened pose latent's squared norm."""
    robust_px: float = 3.0
    """Huber scale on whitened residuals (in sigmas) against outlying matches."""
    side: str = "auto"
    """'right', 'left' or 'auto' (pick the better initial fit)."""
    threads: int = 2
    """torch intra-op threads during the fit (restored after). Two, the machine's cores: on
    the 2-core machine (2026-12-24) the FOCUS-O command took 5.1 s wall against 6.7 with one,
    idle, and 8.3 against 10.1 beside two busy processes with OMP_WAIT_POLICY=PASSIVE (11.6
    against 12.0 without), at the same CPU time; the 5x busy-wait of 2026-12-17 was not seen again."""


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
    sheet_max_std_mm: float = 5.0
    """A photo posed from a plain sheet's sides whose camera centre the fit leaves more
    uncertain than this (one sigma, mm; three sides seen head-on) is left out. Lower keeps
    only sharper cameras, but a reconstruction needs the views more than their last
    millimetres (on the Blender A4 scene leaving out one 9 mm-off view cost 12 % chamfer)."""
    sheet_cue_margin: float = 0.25
    """A photo that shows three of the sheet's sides fits it turned by a quarter (long sides
    for short) as well as upright; the foot's heel-to-toe direction decides. When the best
    turn beats the best quarter-turned one by less than this (difference of the cosines
    between the foot's direction and the sheet's +X), the photo is left out rather than risk
    a camera turned 90 deg (photos_unseen: two views of 53 had been)."""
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
    """Cameras from a board or sheet are refused when the mean FIND foot fitted to the TOC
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
class ReconConfig:
    """The whole reconstruction run (what every result folder's ``config.json`` records)."""

    sfm: SfmConfig = field(default_factory=SfmConfig)
    """FOCUS-SfM settings."""
    optim: OptimConfig = field(default_factory=OptimConfig)
    """FOCUS-O settings."""
    seed: int = 0
    """Seed of the pixel sampling (matching and FOCUS-O samples)."""


@dataclass(frozen=True)
class ReconCommandConfig(ReconConfig):
    """``python -m reconstruct``: the run's :class:`ReconConfig` and what to reconstruct."""

    scene: str = "data/scene"
    """Scene folder (cameras.json or the Foot3D colmap.json layout)."""
    method: str = "all"
    """'sfm' (FOCUS-SfM), 'o' (FOCUS-O), 'sfm+o' (the hybrid) or 'all' (comma-separated
    lists work too)."""
    inputs: str = "oracle"
    """'oracle' (the ground-truth labels, SCENE/oracle/) or 'pred' (network predictions,
    SCENE/pred/)."""
    views: int = 0
    """> 0: use that many views spread evenly around the foot; 0 = all."""
    model: Optional[str] = None
    """A FIND export folder (template.obj, model.onnx, latents.json); None = the vendored FIND."""

    def recon_config(self) -> ReconConfig:
        """The run's :class:`ReconConfig` (its fields of this config)."""
        return ReconConfig(sfm=self.sfm, optim=self.optim, seed=self.seed)


__all__ = ["MatchConfig", "SfmConfig", "OptimConfig", "PoseConfig", "ReconConfig", "ReconCommandConfig",
           "to_dict", "from_dict"]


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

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
    floor_weight: float = 0.0
    """Weight of the floor term (0: off): the mean foot's lowest template points (within
    ``floor_band_m`` of its sole: heel and ball) held at the heights they have on the mean
    foot standing on the world's floor Z = 0; each residual is a point's height off that over
    ``floor_std_m``, their squares averaged and weighted, beside the data term's average.
    Off by default, measured 2026-12-25 on the photos benchmark's 20 sheet runs (photo_v16,
    ``optim.floor_weight=`` 0 / 0.03 / 0.1 / 1): FOCUS-O's length error median 2.7 / 4.3 /
    4.6 / 3.5 mm and arch height 1.5 / 2.1 / 2.4 / 2.4 mm, worse wherever its fit already
    stands within 8 mm of the floor (18 of 20); it holds a fit from three cameras 3 %
    off in focal length on the floor (``tests/test_recon_optim.py``)."""
    floor_std_m: float = 0.002
    """How far (metres, one sigma) the floor term lets the contact points leave Z = 0."""
    floor_band_m: float = 0.002
    """Template points whose height on the mean foot is within this of its lowest are its
    contact points (heel, ball, toes' pads)."""
    lm_rtol: float = 1e-4
    """An LM stage stops when an iteration lowers the objective by less than this (relative).
    On make demo's scene from predictions 1e-5 took 30-40 % more fit time for an objective
    0.03 % lower and the same mesh to 0.01 mm (2026-12-25)."""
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
    """'sfm' (FOCUS-SfM), 'o' (FOCUS-O), 'sfm+o' (the hybrid) or 'all'; several
    comma-separated in quotes (``"method='o,sfm+o'"`` in the shell)."""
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


__all__ = ["MatchConfig", "SfmConfig", "OptimConfig", "ReconConfig", "ReconCommandConfig", "to_dict", "from_dict"]

# Meshes from calibrated views of TOC/normal maps (reconstruct/run.py; every field of the
# sfm and optim groups is documented in reconstruct/config.py).
#   python -m reconstruct scene=DIR method=sfm|o|sfm+o|all inputs=pred|oracle views=N
# writes DIR/recon/METHOD/: mesh.ply, points.ply (SfM), params.json (FOCUS-O), timing.json,
# config.json and, when DIR/mesh.obj exists, metrics.json.
defaults:
  - _self_
  - override hydra/hydra_logging: disabled
  - override hydra/job_logging: disabled

scene: data/scene       # scene folder (cameras.json or Foot3D colmap.json layout)
method: all             # sfm | o | sfm+o | all (comma-separated lists work too)
inputs: oracle          # oracle (ground-truth labels) | pred (network predictions)
views: 0                # >0: use that many views spread evenly around the foot
seed: 0                 # pixel sampling seed
model: null             # a FIND export folder (template.obj, model.onnx, latents.json); null = the vendored FIND
sfm:                    # SfmConfig (reconstruct/config.py documents every key)
  match:
    n_samples: 3000
    max_total: 45000
    mask_threshold: 0.5
    erode: 1
    max_toc_dist: 0.002
    subpixel: "exact"
    upsample: 8
    prefilter: 3.0
    visibility_cos: 0.0
    threads: 2
    max_std: 0.0
  min_views: 2
  refine_iters: 1
  max_reproj_px: 3.0
  floor_tol: 0.001
  outlier_k: 16
  outlier_std: 2.5
  aggregate_normals: true
  poisson_depth: 8
  poisson_point_weight: 4.0
  poisson_samples_per_node: 4.0
  poisson_threads: 1
  crop_margin: 0.001
  height_range: [0.0, 0.15]
  sole: false
  sole_height: 0.02
  sole_inset: 0.003
  sole_spacing: 0.002
  fill_radius: 0.003
  fill_spacing: 0.0015
optim:                  # OptimConfig
  n_samples: 200
  max_total: 7500
  init_samples: 300
  solver: "lm"
  iters_reg: 5
  iters_all: 30
  adam_lr: 0.001
  adam_steps: [500, 500]
  uncertainty: true
  toc_std_floor: 0.0001
  px_std_floor: 0.25
  shape_reg: 0.0001
  pose_reg: 0.0001
  robust_px: 3.0
  side: "auto"

hydra:
  output_subdir: null
  run:
    dir: .
  job:
    chdir: false
  help:
    app_name: reconstruct
    template: |-
      python -m reconstruct: FOCUS-SfM (TOC matching, multi-view triangulation, filtering,
      normal aggregation, screened Poisson) and FOCUS-O (foot model fit by
      uncertainty-weighted reprojection error), and the hybrid sfm+o (SfM points, model
      surface where nothing was seen).

      Usage: python -m reconstruct scene=DIR [method=sfm|o|sfm+o|all] [inputs=oracle|pred]
                                   [views=N] [seed=S] [sfm.KEY=V] [optim.KEY=V]
      Output: DIR/recon/METHOD/{mesh.ply, points.ply, params.json, timing.json, config.json,
              metrics.json (when DIR/mesh.obj exists)}, written atomically.

      == Config ==
      $CONFIG

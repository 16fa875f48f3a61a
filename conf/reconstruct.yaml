# Meshes from calibrated views of TOC/normal maps (reconstruct/run.py). Every key and its
# default is reconstruct/config.py's (ReconCommandConfig: scene, method, inputs, views, seed,
# model and the groups sfm and optim, documented there; `--help` lists every key). This file
# holds only hydra's settings.
#   python -m reconstruct scene=DIR method=sfm|o|sfm+o|all inputs=pred|oracle views=N
# writes DIR/recon/METHOD/: mesh.ply, points.ply (SfM), params.json (FOCUS-O), timing.json,
# config.json and, when DIR/mesh.obj exists, metrics.json.
defaults:
  - reconstruct_defaults
  - _self_
  - override hydra/hydra_logging: disabled
  - override hydra/job_logging: disabled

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

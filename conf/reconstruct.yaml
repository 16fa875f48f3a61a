# Meshes from calibrated views of TOC/normal maps (reconstruct/run.py). The sfm and optim
# groups and their defaults come from reconstruct/config.py (SfmConfig, OptimConfig,
# documented there; `--help` lists every key).
#   python -m reconstruct scene=DIR method=sfm|o|sfm+o|all inputs=pred|oracle views=N
# writes DIR/recon/METHOD/: mesh.ply, points.ply (SfM), params.json (FOCUS-O), timing.json,
# config.json and, when DIR/mesh.obj exists, metrics.json.
defaults:
  - reconstruct_defaults
  - _self_
  - override hydra/hydra_logging: disabled
  - override hydra/job_logging: disabled

scene: data/scene       # scene folder (cameras.json or Foot3D colmap.json layout)
method: all             # sfm | o | sfm+o | all (comma-separated lists work too)
inputs: oracle          # oracle (ground-truth labels) | pred (network predictions)
views: 0                # >0: use that many views spread evenly around the foot
seed: 0                 # pixel sampling seed
model: null             # a FIND export folder (template.obj, model.onnx, latents.json); null = the vendored FIND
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

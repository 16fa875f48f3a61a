# Score reconstructions against the ground truth (reconstruct/eval.py).
#   python -m reconstruct.eval scene=DIR [methods=[sfm,o]] [cut=0.10] [n=10000] [seed=0]
# For every DIR/recon/METHOD/mesh.ply: the paper's chamfer (mm) and normal (deg) errors
# against DIR/mesh.obj, written to DIR/recon/METHOD/metrics.json, and a table on stdout.
# Every key and its default comes from reconstruct/eval.py (EvalConfig: scene, methods, and
# foot/geometry/metrics.py's EvalSettings: cut, n, seed; documented there, `--help` lists them); this
# file holds only hydra's settings.
defaults:
  - reconstruct_eval_defaults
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
    app_name: reconstruct.eval
    template: |-
      python -m reconstruct.eval: score every DIR/recon/METHOD/mesh.ply against DIR/mesh.obj
      (cut at 10 cm, 10,000 samples per mesh, closest-point pairs both ways: chamfer mm and
      normal deg, mean / median / RMSE), write recon/METHOD/metrics.json, print a table.

      Usage: python -m reconstruct.eval scene=DIR [methods=[sfm,o]] [cut=0.10] [n=10000] [seed=0]

      == Config ==
      $CONFIG

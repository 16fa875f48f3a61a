# `make demo` = python -m pipeline.demo (pipeline/demo_config.py documents every field).
#   python -m pipeline.demo [config=conf/demo.yaml] [key=value ...]
#   e.g. a quick wiring check:  out=/tmp/demo data.n=16 train.steps=50 scene.views=5
#                               scene.width=240 scene.height=320
# Each stage is skipped when its stamp (OUT/stamps/STAGE.json) matches these settings and
# its outputs are intact; changing a group redoes that stage and the stages after it.
out: demo                 # everything the demo writes
cache_dir: null           # foot model + stand-in scans (null: $FOCUS_CACHE or ./cache)
held_out: scan_07         # left out of training; the eval scene shows this scan
threads: 2                # OMP / torch / Cycles threads of every stage
progress_s: 30            # seconds between progress lines of a running stage

data:                     # python -m synth.dataset (training shards)
  n: 160                  # samples
  shard_size: 20
  width: 240              # rendered size (training crops/resizes to train.width x height)
  height: 320
  spp: 4                  # Cycles samples per pixel, denoised
  seed: 0
  workers: 1              # render processes (1 is fastest on 2 cores)

train:                    # the predictor: the shipped checkpoint, or python -m train
  from_scratch: false     # true: render data.n samples and train first (make demo-train); false: models/foot_predictor.ckpt
  steps: 2000
  width: 96
  height: 128
  batch_size: 8
  seed: 0
  workers: 1              # DataLoader processes
  device: auto            # auto | cpu | cuda
  val_scans: []           # no validation split: the eval scene of held_out is the test

scene:                    # python -m synth.scene (eval scene of held_out)
  views: 15
  width: 480
  height: 640
  spp: 16
  seed: 0

recon:                    # python -m reconstruct
  method: all             # sfm | o | sfm+o | all
  inputs: [pred, oracle]  # network predictions, and the ground-truth labels (upper bound)

report:                   # OUT/report.html and OUT/screenshot.png
  train_samples: 4
  eval_views: 3
  tile_px: 160
  mesh_px: 260
  error_max_mm: 10.0      # top of the per-vertex error colour map
  screenshot: true
  window: [1280, 2400]

# Training of the TOC / normal / mask predictor (train/config.py documents every field).
#   python -m train data=DIR out=DIR steps=N width=W height=H [device=cpu] [batch_size=8] ...
#   torchrun --nproc_per_node=2 -m train data=DIR out=DIR ...   (DDP: gloo on CPU, nccl on GPU)
data: data/shards          # folder of shard-*.tar (+ index .json), from `make dataset`
val_data: null             # a second shard folder for validation only (held-out scans); null = hold out val_scans of data
out: runs/train            # run folder: last.ckpt, tb/, grids/, metrics.json(l)
steps: 2000                # optimiser steps per process
epochs: null               # when set, overrides steps (counts training samples)
width: 96                  # training image size, multiples of 2^len(model.widths)
height: 128
batch_size: 8              # per process
seed: 0
device: auto               # auto | cpu | cuda
amp: true                  # mixed precision on CUDA (bfloat16 when supported)
workers: 2                 # DataLoader worker processes (0 = in the main process)
shuffle_buffer: 32        # raw samples held per stream for shuffling (~2-5 MB each at 480x640)
val_scans: null            # held-out scan ids; null = the last scan id in sorted order
val_every: 250
val_max_samples: 64
ckpt_every: 250
log_every: 10
resume: true               # continue from OUT/last.ckpt when present
toc_box_m: null            # template box (m) for TOC errors in mm; null = foot.model's
toc_box_fallback_m: [0.27, 0.11, 0.15]
max_bad_fraction: 0.25     # more unreadable shards than this fraction stop the run before training
budget_s: null             # wall-clock budget of this invocation (s): validate, checkpoint, stop
stop_at: null              # stop at this step as if interrupted (checkpoint; resume later)
channels_last: true        # NHWC memory layout: faster convolutions, same results
model:
  widths: [16, 24, 48, 96, 160]
  blocks: 1
  norm: batch
  logvar_min: -16.0
  logvar_max: 4.0
  kappa_min: 0.01
aug:
  enabled: true
  zoom: [0.9, 1.6]
  shift: 0.15
  rotate_deg: 25.0
  flip_p: 0.5
  exposure_stops: 0.7
  brightness: 0.15
  contrast: 0.2
  saturation: 0.2
  hue: 0.03
  blur_p: 0.2
  blur_sigma: [0.3, 1.2]
  noise_p: 0.3
  noise_std: 0.02
  jpeg_p: 0.5
  jpeg_quality: [40, 95]
  white_balance: 0.12
  motion_blur_p: 0.15
  motion_blur_px: [2.0, 7.0]
  shadow_p: 0.25
  shadow_strength: [0.25, 0.65]
  foot_crop_p: 0.8           # > 0: crop on the foot box (prob.); predict then refines on the foot crop
  foot_margin: [1.3, 1.9]    # foot crop size / foot box size (log-uniform)
  foot_shift: 0.08           # foot crop centre jitter (fraction of the crop)
  foot_max_scale: 3.0        # at most this many output pixels per source pixel
loss:
  mask: 1.0
  toc: 1.0
  normal: 0.2
  fg_threshold: 0.5
  toc_beta: 0.0              # 0 = the paper's NLL; 0.5 = beta-NLL (mean keeps learning under large sigma)
optim:
  lr: 0.002
  weight_decay: 0.0001
  warmup_steps: 50
  final_lr_frac: 0.05
  grad_clip: 1.0
hydra:
  run:
    dir: ${out}
  output_subdir: .hydra
  job:
    chdir: false
  help:
    app_name: train
    template: |-
      python -m train: train the FOCUS-style TOC / normal / mask predictor on webdataset shards.

      Usage: python -m train data=DIR out=DIR steps=N width=W height=H [key=value ...]
             torchrun --nproc_per_node=N -m train ...   (data-parallel, same config)

      Writes OUT/last.ckpt (atomic; resumed from when present), OUT/tb/ (TensorBoard),
      OUT/grids/step_N.png and OUT/metrics.json(l) at each validation. Every key below can be
      overridden as key=value (nested: model.widths=[16,32,64,128,192], optim.lr=1e-3).

      == Config ==
      $CONFIG

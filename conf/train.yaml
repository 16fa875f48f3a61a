# Training of the TOC / normal / mask predictor.
#   python -m train data=DIR out=DIR steps=N width=W height=H [device=cpu] [batch_size=8] ...
#   torchrun --nproc_per_node=2 -m train data=DIR out=DIR ...   (DDP: gloo on CPU, nccl on GPU)
# Every key and its default comes from train/config.py (TrainConfig and its groups model,
# aug, loss, optim, documented there); `python -m train --help` lists them. This file holds
# only hydra's settings and whatever this command sets differently (nothing, today).
defaults:
  - train_defaults
  - _self_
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

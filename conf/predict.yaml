# Prediction EXRs from a trained checkpoint (train/predict.py documents every field).
#   python -m train.predict scene=DIR                      -> DIR/pred/NAME.exr
#   python -m train.predict images=DIR out=DIR             -> OUT/NAME.exr (phone photos: JPEG, EXIF turn)
ckpt: null           # checkpoint; null = the shipped models/foot_predictor.ckpt
scene: null
images: null
video: null
out: null            # scene: default SCENE/pred
batch_size: 4
device: auto         # auto | cpu | cuda
amp: true            # mixed precision on CUDA
long_side: null      # network input long side; null = the training long side
threshold: 0.5       # TOC and normal are 0 where the mask probability is below this
previews: true       # OUT/previews/NAME.png
channels_last: true  # NHWC memory layout (faster on CPU)
refine: null         # second pass on the foot crop; null = when trained with aug.foot_crop_p > 0
defaults:
  - _self_
  - override hydra/job_logging: stdout
hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
  help:
    app_name: train.predict
    template: |-
      python -m train.predict: per-pixel foot mask probability, TOC mean and std, normal and
      normal uncertainty (degrees) as float EXRs, plus PNG previews.

      Usage: python -m train.predict scene=DIR                     (DIR/rgb/*.png -> DIR/pred/)
             python -m train.predict images=DIR out=DIR            (photos DIR/*.jpg|png -> OUT/)
      Without ckpt= the shipped models/foot_predictor.ckpt is used.
             python -m train.predict ckpt=PATH video=FILE out=DIR  (needs ffmpeg)

      == Config ==
      $CONFIG

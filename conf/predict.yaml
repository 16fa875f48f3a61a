# Prediction EXRs from a trained checkpoint. Every key and its default comes from
# train/predict.py (PredictConfig, documented there); this file holds hydra's settings.
#   python -m train.predict scene=DIR                      -> DIR/pred/NAME.exr
#   python -m train.predict images=DIR out=DIR             -> OUT/NAME.exr (phone photos: JPEG, EXIF turn)
#   (no ckpt=: the shipped models/foot_predictor.ckpt)
defaults:
  - predict_defaults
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
             python -m train.predict ckpt=PATH video=FILE out=DIR  (needs ffmpeg)
      Without ckpt= the shipped models/foot_predictor.ckpt is used.

      == Config ==
      $CONFIG

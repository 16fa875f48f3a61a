# A calibrated eval scene of one foot rendered with Blender/Cycles (synth/scene.py).
#   python -m synth.scene out=DIR views=N width=W height=H spp=S scan=ID seed=I
# Writes OUT/rgb/NAME.png, OUT/cameras.json (OpenCV), OUT/mesh.obj (posed ground truth,
# metres, world frame, sole on Z=0), OUT/oracle/NAME.exr (toc, normal, mask, depth), OUT/scene.json.
# Every key and its default is synth/command_config.py's (SceneConfig and its groups appearance,
# render, documented there; `--help` lists them): what an eval scene does differently from a
# training sample (16 spp, ring cameras, no clutter, the shin always up past the cameras) is
# SceneConfig's defaults. This file holds only hydra's settings.
defaults:
  - scene_defaults
  - _self_
  - override hydra/hydra_logging: disabled
  - override hydra/job_logging: disabled

hydra:
  help:
    app_name: synth.scene
    template: |-
      python -m synth.scene: render a calibrated eval scene of one foot (rgb/*.png,
      cameras.json in the OpenCV convention, mesh.obj ground truth, oracle/*.exr labels).

      Usage: python -m synth.scene [KEY=VALUE ...]
        e.g. python -m synth.scene out=data/scene views=30 width=480 height=640 spp=16 scan=scan_07 seed=0
      An existing complete scene rendered with the same configuration is kept as is.
      Keys (defaults: synth/command_config.py's SceneConfig):

      $CONFIG
  output_subdir: null
  run:
    dir: .

# A calibrated eval scene of one foot rendered with Blender/Cycles (synth/scene.py).
#   python -m synth.scene out=DIR views=N width=W height=H spp=S scan=ID seed=I
# Writes OUT/rgb/NAME.png, OUT/cameras.json (OpenCV), OUT/mesh.obj (posed ground truth,
# metres, world frame, sole on Z=0), OUT/oracle/NAME.exr (toc, normal, mask, depth), OUT/scene.json.
# Render/appearance keys and defaults: synth/config.py (RenderSettings, Appearance); this
# file sets what an eval scene does differently (16 spp, no clutter).
defaults:
  - scene_defaults
  - _self_
  - override hydra/hydra_logging: disabled
  - override hydra/job_logging: disabled

out: data/scene         # scene folder (replaced atomically; kept as is when already rendered with this config)
views: 30               # number of views
spp: 16
seed: 0
scan: null              # scan id; null = the last scan of the set (held out of the default training set)
side: right             # right | left (a left foot is the mirrored scan)
sheet: null             # a4 | letter | aruco_a3 (printed marker frame): a sheet under the foot (metric scale for photos without calibration)
pose_scale: 0.5         # fraction of the pose limits for the random articulation (0 = captured pose)
elevations_deg: [20.0, 45.0, 70.0]   # one camera ring per elevation
distance: [0.35, 0.45]  # camera distance range, metres
focal_px: null          # fx = fy in pixels; null = 500 * width / 480 (Foot3D-like: 500 px at 480x640)
scans: null             # folder of scan folders; null = built-in stand-ins
cache_dir: null
hdri_dir: null          # null = the 8 CC0 HDRIs of the bpy wheel; sky = the procedural sky
texture_dir: null       # null = the CC0 floor photos of scikit-image
appearance:
  n_distractors: [0, 0] # no clutter in an eval scene
  leg_prob: 1.0         # the shin above the cut, as in a photo
  leg_length: [0.7, 0.9] # up past every camera: no view looks down into the top of the tube

hydra:
  help:
    app_name: synth.scene
    template: |-
      python -m synth.scene: render a calibrated eval scene of one foot (rgb/*.png,
      cameras.json in the OpenCV convention, mesh.obj ground truth, oracle/*.exr labels).

      Usage: python -m synth.scene [KEY=VALUE ...]
        e.g. python -m synth.scene out=data/scene views=30 width=480 height=640 spp=16 scan=scan_07 seed=0
      An existing complete scene rendered with the same configuration is kept as is.
      Keys (defaults: synth/config.py, then conf/scene.yaml):

      $CONFIG
  output_subdir: null
  run:
    dir: .

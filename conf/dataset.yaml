# SynFoot2-style training shards rendered with Blender/Cycles (synth/dataset.py).
#   python -m synth.dataset out=DIR n=N shard_size=K width=W height=H spp=S seed=I
#       [scans=FOLDER] [scan_ids=[a,b]] [exclude=[scan_07]] [hdri_dir=DIR] [texture_dir=DIR]
#       [device=cpu|gpu|auto] [workers=W] [shards=[0,3]]
#   cluster (one job per shard, resumable):
#   python -m synth.dataset -m hydra/launcher=render_slurm out=DIR n=N 'shards=[0],[1],[2]'
# The defaults (48 samples, 480x640, 4 spp + denoising) take about 15 minutes on this shared
# 2-core machine (~12 CPU-s per sample, ~20 s wall under the usual load; ~5 min when idle;
# see benchmarks/render.py).
defaults:
  - _self_
  - override hydra/hydra_logging: disabled
  - override hydra/job_logging: disabled

out: data/shards        # output folder: shard-XXXXXX.tar + .json index, dataset.json
n: 48                   # number of samples
shard_size: 12          # samples per shard (= per job; keep shards >= train workers)
width: 480
height: 640
spp: 4                  # Cycles samples per pixel (OpenImageDenoise on top)
seed: 0                 # run seed: sample i is drawn from SeedSequence([seed, i])
scans: null             # folder of scan folders (mesh.obj + texture + baked.npz); null = built-in stand-ins
scan_ids: null          # keep only these scan ids
exclude: null           # drop these scan ids (e.g. a held-out eval scan)
cache_dir: null         # where the built-in model/scans are cached (null: $FOCUS_CACHE or ./cache)
hdri_dir: null          # folder of .hdr/.exr environment maps; null = procedural sky + lights
texture_dir: null       # folder of floor images; null = built-in procedural floors
device: auto            # cpu | gpu | auto (CUDA/OptiX when present)
workers: 1              # spawned render processes (0 = render in this process)
threads: 0              # Cycles threads per process (0 = all cores, shared out between workers)
shards: null            # render only these shard indices (cluster jobs); null = all
labels: raster          # raster: exact labels ray-cast from the posed geometry; pass: a Blender label pass (1 spp, point filter); single: from the beauty render
retries: 2              # extra attempts before a sample is recorded as failed
reset_every: 50         # reset Blender every N samples (flat memory)
render:                 # remaining Cycles settings (synth.config.RenderSettings)
  adaptive_threshold: 0.05
  denoise: true
  max_bounces: 4
  filter_width: 1.5
camera:                 # synth.config.CameraShell (metres, degrees)
  distance: [0.25, 0.55]
  elevation_deg: [5.0, 89.0]
  azimuth_deg: [0.0, 360.0]
  roll_deg: [-20.0, 20.0]
  lookat_jitter: 0.03
  focal_ratio: [0.8, 1.3]
  min_height: 0.02
appearance:             # synth.config.Appearance
  left_prob: 0.5
  pose_scale: 1.0
  hdri_strength: [0.4, 1.3]
  sky_strength: [0.2, 0.8]
  sun_elevation_deg: [10.0, 80.0]
  sky_types: [PREETHAM, HOSEK_WILKIE]
  n_lights: [0, 2]
  light_energy: [2.0, 25.0]
  skin_tint: 0.08
  skin_brightness: [0.5, 1.25]
  skin_roughness: [0.45, 0.8]
  skin_subsurface: [0.0, 0.3]
  floor_scale: [1.0, 8.0]
  n_distractors: [0, 2]  # clutter objects around the foot (may occlude it)

hydra:
  help:
    app_name: synth.dataset
    template: |-
      python -m synth.dataset: render SynFoot2-style training shards (webdataset tars of
      one EXR + one JSON label per sample) with headless Blender/Cycles.

      Usage: python -m synth.dataset [KEY=VALUE ...]
        e.g. python -m synth.dataset out=data/shards n=48 shard_size=12 width=480 height=640 spp=4 seed=0
             python -m synth.dataset hdri_dir=~/hdris texture_dir=~/floors device=gpu
             python -m synth.dataset -m hydra/launcher=render_slurm n=100000 shard_size=500 'shards=range(0,200)'
      Rerunning the same command resumes: complete shards and staged samples are kept.
      Keys (defaults from conf/dataset.yaml; nested ones as camera.distance=[0.3,0.5]):

      $CONFIG
  output_subdir: null   # no .hydra/ folders in the repository
  run:
    dir: .
  sweep:
    dir: ${out}/.multirun
    subdir: ${hydra.job.num}

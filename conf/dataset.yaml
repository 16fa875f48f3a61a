# SynFoot2-style training shards rendered with Blender/Cycles (synth/dataset.py).
#   python -m synth.dataset out=DIR n=N shard_size=K width=W height=H spp=S seed=I
#       [scans=FOLDER] [scan_ids=[a,b]] [exclude=[scan_07]] [hdri_dir=DIR] [texture_dir=DIR]
#       [device=cpu|gpu|auto] [workers=W] [shards=[0,3]]
#   cluster (one job per shard, resumable):
#   python -m synth.dataset -m hydra/launcher=render_slurm out=DIR n=N 'shards=[0],[1],[2]'
# The render, camera and appearance keys and their defaults come from synth/config.py
# (RenderSettings, CameraShell, Appearance, documented there; `--help` lists them all); this
# file sets only what the dataset does differently: training samples at 192x256, 2 spp +
# denoising, four cameras per scene (about 0.8 CPU-s per sample: benchmarks/render.py).
defaults:
  - dataset_defaults
  - _self_
  - override hydra/hydra_logging: disabled
  - override hydra/job_logging: disabled

out: data/shards        # output folder: shard-XXXXXX.tar + .json index, dataset.json
n: 48                   # number of samples
shard_size: 12          # samples per shard (= per job; keep shards >= train workers)
width: 192               # training resolution (portrait), the foot framed as training crops it
height: 256
spp: 2                  # Cycles samples per pixel (OpenImageDenoise on top)
seed: 0                 # run seed: scene k from SeedSequence([seed, k]), camera i from SeedSequence([seed, i, 1])
scans: null             # folder of scan folders (mesh.obj + texture + baked.npz); null = built-in stand-ins
scan_ids: null          # keep only these scan ids
exclude: null           # drop these scan ids (e.g. a held-out eval scan)
cache_dir: null         # where the built-in model/scans are cached (null: $FOCUS_CACHE or ./cache)
hdri_dir: null          # folder of .hdr/.exr maps; null = the 8 CC0 HDRIs of the bpy wheel; sky = procedural sky
texture_dir: null       # folder of floor photos; null = the CC0 photos of scikit-image (brick, grass, gravel)
workers: 1              # spawned render processes (0 = render in this process)
shards: null            # render only these shard indices (cluster jobs); null = all
labels: raster          # raster: exact labels ray-cast from the posed geometry; pass: a Blender label pass (1 spp, point filter); single: from the beauty render
retries: 2              # extra attempts before a sample is recorded as failed
reset_every: 50         # reset Blender every N samples (flat memory)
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
      Keys (defaults: synth/config.py, then conf/dataset.yaml; nested ones as camera.framing=[0.5,0.9]):

      $CONFIG
  output_subdir: null   # no .hydra/ folders in the repository
  run:
    dir: .
  sweep:
    dir: ${out}/.multirun
    subdir: ${hydra.job.num}

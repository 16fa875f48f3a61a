# SynFoot2-style training shards rendered with Blender/Cycles (synth/dataset.py).
#   python -m synth.dataset out=DIR n=N shard_size=K width=W height=H spp=S seed=I
#       [scans=FOLDER] [scan_ids=[a,b]] [exclude=[scan_07]] [hdri_dir=DIR] [texture_dir=DIR]
#       [device=cpu|gpu|auto] [workers=W] [shards=[0,3]]
#   cluster (one job per shard, resumable):
#   python -m synth.dataset -m hydra/launcher=render_slurm out=DIR n=N 'shards=[0],[1],[2]'
# Every key and its default is synth/command_config.py's (DatasetConfig and its groups camera,
# appearance, render, documented there; `--help` lists them all with their documentation).
# This file holds only hydra's settings; a key set here would be a preset's override of a
# dataclass default (tests/test_config.py refuses one the dataclass lacks or repeats).
defaults:
  - dataset_defaults
  - _self_
  - override hydra/hydra_logging: disabled
  - override hydra/job_logging: disabled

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
      Keys (defaults: synth/command_config.py's DatasetConfig; nested ones as camera.framing=[0.5,0.9]):

      $CONFIG
  output_subdir: null   # no .hydra/ folders in the repository
  run:
    dir: .
  sweep:
    dir: ${out}/.multirun
    subdir: ${hydra.job.num}

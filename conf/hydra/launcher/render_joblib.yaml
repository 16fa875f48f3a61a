# Local parallel shards with hydra's joblib launcher (one process per shard job):
#   python -m synth.dataset -m hydra/launcher=render_joblib n=400 shard_size=50 'shards=[0],[1],[2],[3]'
defaults:
  - joblib
n_jobs: 2
backend: loky   # spawn-like worker processes (never fork after import bpy)

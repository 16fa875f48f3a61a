# One SLURM job per shard with hydra's submitit launcher; each job resumes where it stopped:
#   python -m synth.dataset -m hydra/launcher=render_slurm out=/scratch/synfoot n=100000 \
#       shard_size=500 device=gpu 'shards=range(0,200)'   # one job per shard index
# Edit partition/gpus/time for your cluster (or override: hydra.launcher.partition=gpu).
defaults:
  - submitit_slurm
timeout_min: 240
cpus_per_task: 8
gpus_per_node: 1
tasks_per_node: 1
mem_gb: 16
nodes: 1
partition: null
array_parallelism: 64
submitit_folder: ${hydra.sweep.dir}/.submitit/%j

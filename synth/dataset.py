"""Render SynFoot2-style training shards: ``python -m synth.dataset out=DIR n=N ...``.

Every key and its default: :class:`synth.command_config.DatasetConfig` (documented there; ``--help``
lists them); ``conf/dataset.yaml`` holds hydra's settings. Examples::

    python -m synth.dataset out=data/shards n=48 shard_size=12 width=480 height=640 spp=4 seed=0
    python -m synth.dataset out=/tmp/x n=8 shard_size=4 width=64 height=48 spp=2 workers=0
    python -m synth.dataset hdri_dir=~/hdris texture_dir=~/floors device=gpu workers=1
    python -m synth.dataset -m hydra/launcher=render_slurm n=100000 shard_size=500 'shards=range(0,200)'

Resumable: rerun the same command and only missing samples are rendered. The resolved
configuration (the DatasetConfig tree, less the keys that change only speed or which shards
run) is kept in ``OUT/dataset.json``; a different configuration in the same folder is
refused (it would mix two datasets).

This module is the command (its keys, ``--help`` and checks need only the config); the work
is :mod:`synth.dataset_run`, imported once the keys are checked.
"""
from __future__ import annotations

from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import OmegaConf

from foot.config import from_dict, to_dict
from foot.config_hydra import hydra_main
from foot.errors import cli_errors
from synth.command_config import DatasetConfig


def task(config: dict) -> None:
    """One hydra job: render (a cluster job renders in its own process)."""
    from synth.dataset_run import run  # noqa: PLC0415  (dispatch, after the keys are checked: torch, trimesh, +1.5 s on --help)

    with cli_errors(RuntimeError):
        cfg = OmegaConf.create(to_dict(from_dict(DatasetConfig, config)))  # the resolved DatasetConfig tree
        summary = run(cfg, in_process=HydraConfig.get().mode == RunMode.MULTIRUN)
    print(f"done: {summary['rendered']} rendered, {summary['skipped']} already there, "
          f"{summary['failed']} failed, {summary['shards']} shards in {summary['out']}")


def main() -> None:
    """``conf/dataset.yaml`` (hydra's settings) over :class:`synth.command_config.DatasetConfig`."""
    hydra_main("dataset", DatasetConfig, task, check=lambda c: from_dict(DatasetConfig, c))


if __name__ == "__main__":
    main()

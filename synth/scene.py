"""Render a calibrated eval scene: ``python -m synth.scene out=DIR views=N ... scan=ID seed=I``.

Every key and its default: :class:`synth.command_config.SceneConfig` (documented there; ``--help``
lists them); ``conf/scene.yaml`` holds hydra's settings. The scene folder (DESIGN.md layout)::

    OUT/rgb/NAME.png        display sRGB, 8 bit
    OUT/cameras.json        OpenCV K, R, t, width, height per view (foot.scene writer)
    OUT/mesh.obj            the posed ground-truth foot, metres, world frame, sole on Z = 0
    OUT/oracle/NAME.exr     ground-truth mask, toc, normal (float), depth
    OUT/scene.json          the job spec (seed, scan, pose, world, floor, cameras...)

The folder is built under a temporary name and renamed into place, so it is never
half-written; rerunning with the same configuration keeps an existing complete scene.

This module is the command (its keys, ``--help`` and checks need only the config); the work
is :mod:`synth.scene_run`, imported once the keys are checked.
"""
from __future__ import annotations

from omegaconf import OmegaConf

from foot.config import from_dict
from foot.config_hydra import hydra_main
from foot.errors import cli_errors
from synth.command_config import SceneConfig


def main() -> None:
    """``conf/scene.yaml`` (hydra's settings) over :class:`synth.command_config.SceneConfig`."""
    hydra_main("scene", SceneConfig, task, check=scene_config)


def scene_config(config):
    """The :class:`synth.command_config.SceneConfig` of a config mapping (ValueError naming a bad key)."""
    if OmegaConf.is_config(config):
        config = OmegaConf.to_container(config, resolve=True)
    return from_dict(SceneConfig, config)


def task(config) -> None:
    """Render (or keep) the eval scene of a resolved config (a mapping or a SceneConfig)."""
    from synth.scene_run import make_scene  # noqa: PLC0415  (dispatch, after the keys are checked: torch, trimesh, +1.5 s on --help)

    with cli_errors(RuntimeError):
        cfg = config if isinstance(config, SceneConfig) else scene_config(config)
        line = make_scene(cfg)
    print(line)


if __name__ == "__main__":
    main()

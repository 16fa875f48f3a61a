"""The hydra commands (``foot.config_hydra.hydra_main``) and their config dataclasses, for the tests
that compose their configs as the commands do."""
from __future__ import annotations

#: config name (conf/NAME.yaml) -> the command's module
MODULES = {"train": "train", "predict": "train.predict", "dataset": "synth.dataset", "scene": "synth.scene",
           "reconstruct": "reconstruct", "reconstruct_eval": "reconstruct.eval"}


def command_config(name: str) -> type:
    """The config dataclass whose defaults conf/NAME.yaml composes over."""
    from reconstruct.config import ReconCommandConfig
    from reconstruct.eval import EvalConfig
    from synth.command_config import DatasetConfig, SceneConfig
    from train.config import PredictConfig, TrainConfig

    return {"train": TrainConfig, "predict": PredictConfig, "dataset": DatasetConfig, "scene": SceneConfig,
            "reconstruct": ReconCommandConfig, "reconstruct_eval": EvalConfig}[name]


def defaults(name: str) -> dict:
    """The command's defaults as hydra_main registers them (``NAME_defaults``)."""
    from foot.config import to_dict

    return to_dict(command_config(name)())


def dataset_cfg(**over):
    """synth.dataset's config as its command line gets it: the dataclass defaults,
    conf/dataset.yaml and the overrides ``over``."""
    from omegaconf import OmegaConf

    from foot.config_hydra import compose
    from synth.command_config import cli_defaults

    return OmegaConf.create(compose("dataset", cli_defaults(), over))

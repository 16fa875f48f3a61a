"""``python -m train data=DIR out=DIR steps=N width=W height=H``: see ``conf/train.yaml``."""
from __future__ import annotations

import hydra
from omegaconf import DictConfig, OmegaConf

from foot.errors import cli_errors
from foot.config import from_dict
from train.config import TrainConfig
from train.loop import train


@hydra.main(config_path="../conf", config_name="train", version_base=None)
def main(cfg: DictConfig) -> None:
    """Resolve the hydra config into a TrainConfig and train; bad input -> one error line."""
    with cli_errors():
        train(from_dict(TrainConfig, OmegaConf.to_container(cfg, resolve=True)))


if __name__ == "__main__":
    main()

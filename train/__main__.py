"""``python -m train data=DIR out=DIR steps=N width=W height=H``: see ``conf/train.yaml``."""
from __future__ import annotations

import sys

import hydra
from omegaconf import DictConfig, OmegaConf

from foot.atomic import check_writable
from foot.errors import cli_errors
from foot.config import from_dict
from train.config import TrainConfig
from train.loop import train


@hydra.main(config_path="../conf", config_name="train", version_base=None)
def main(cfg: DictConfig) -> None:
    """Resolve the hydra config into a TrainConfig and train; bad input -> one error line."""
    with cli_errors():
        train(from_dict(TrainConfig, OmegaConf.to_container(cfg, resolve=True)))


def check_out_argument(argv: list[str]) -> None:
    """hydra makes its run folder ``out=`` before the program starts: check it first, so an
    unwritable place ends in one line too."""
    out = next((a.split("=", 1)[1] for a in argv if a.startswith("out=")), None)
    if out:
        with cli_errors():
            check_writable(out)


if __name__ == "__main__":
    check_out_argument(sys.argv[1:])
    main()

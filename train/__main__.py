"""``python -m train data=DIR out=DIR steps=N width=W height=H``: every key and default is
:class:`train.config.TrainConfig`'s (``conf/train.yaml`` holds hydra's settings)."""
from __future__ import annotations

import sys

from foot.atomic import check_writable
from foot.config import from_dict, hydra_main, to_dict
from foot.errors import cli_errors
from train.config import TrainConfig
from train.loop import train


def run(config: dict) -> None:
    """Build the TrainConfig of a resolved hydra config and train; bad input -> one error line."""
    with cli_errors():
        train(from_dict(TrainConfig, config))


def main() -> None:
    check_out_argument(sys.argv[1:])
    hydra_main("train", to_dict(TrainConfig()), run, check=lambda c: from_dict(TrainConfig, c))


def check_out_argument(argv: list[str]) -> None:
    """hydra makes its run folder ``out=`` before the program starts: check it first, so an
    unwritable place ends in one line too."""
    out = next((a.split("=", 1)[1] for a in argv if a.startswith("out=")), None)
    if out:
        with cli_errors():
            check_writable(out)


if __name__ == "__main__":
    main()

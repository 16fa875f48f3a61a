"""``python -m train data=DIR out=DIR steps=N width=W height=H``: every key and default is
:class:`train.config.TrainConfig`'s (``conf/train.yaml`` holds hydra's settings).

A shim: ``--help`` and the checks of the keys need only the config; :mod:`train.loop` (torch)
is imported once they pass."""
from __future__ import annotations

from foot.io.atomic import check_writable
from foot.config import from_dict, to_dict
from foot.config_hydra import hydra_main
from foot.errors import cli_errors
from train.config import TrainConfig


def run(config: dict) -> None:
    """Build the TrainConfig of a resolved hydra config and train; bad input -> one error line."""
    from train.loop import train  # noqa: PLC0415  (dispatch, after the keys are checked: torch, +2 s on --help)

    with cli_errors():
        train(from_dict(TrainConfig, config))


def check(config: dict) -> None:
    """What hydra_main checks before hydra writes anything: hydra makes its run folder
    (``out=``, see conf/train.yaml) before the program starts, so an unwritable ``out`` is
    refused first (OSError naming it), then the config must build a TrainConfig."""
    check_writable(config["out"])
    from_dict(TrainConfig, config)


def main() -> None:
    hydra_main("train", to_dict(TrainConfig()), run, check=check)


if __name__ == "__main__":
    main()
